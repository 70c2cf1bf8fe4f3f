"""Names that cannot be shown or sent: refused by the URDF canonicaliser, the library and the CLI alike.

A robot, link or joint name may hold any visible character and the plain space, but no control
(CR, LF, tab: written in XML as character references), format (the bidi override U+202E, the
zero-width space U+200B, the byte-order mark U+FEFF), line or paragraph separator, and no space
other than U+0020 (the no-break space U+00A0). The expected code point of each message is
computed here from the character itself (``ord``), not copied from the code under test. Legal
non-ASCII names (``gelenk_ü``, ``関節``) are kept, and the service's header encoding of them
round-trips through the standard library's percent-decoder.
"""

from __future__ import annotations

import unicodedata
from urllib.parse import unquote

import pytest

import jacserve
from jacserve.core.errors import URDFError
from jacserve.model.urdf import canonicalize, check_name, name_problem
from jacserve.service.npy import header_value, label_headers

from helpers import run_cli

#: (the name as written in the XML attribute, the character that must be named)
BAD = [
    ("tip&#13;&#10;X-Evil: 1", "\r"),
    ("tip\u202egpj", "\u202e"),
    ("ti\u200bp", "\u200b"),
    ("\ufefftip", "\ufeff"),
    ("a\u2028b", "\u2028"),
    ("a\u00a0b", "\u00a0"),
    ("a&#9;b", "\t"),
    ("a\u2066b", "\u2066"),  # LEFT-TO-RIGHT ISOLATE, another bidi control
]
GOOD = ["gelenk_ü", "関節", "my tip", "tool0", "a%20b"]


def _urdf(robot: str = "r", link: str = "tip", joint: str = "j") -> str:
    return f"""<robot name="{robot}"><link name="base"/><link name="{link}"/>
<joint name="{joint}" type="revolute"><parent link="base"/><child link="{link}"/><axis xyz="0 0 1"/>
<limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>"""


def _code(char: str) -> str:
    return f"U+{ord(char):04X}"


@pytest.mark.parametrize("where", ["robot", "link", "joint"])
@pytest.mark.parametrize("name,char", BAD, ids=[_code(c) for _, c in BAD])
def test_a_name_with_an_invisible_character_is_one_line_urdf_error(where, name, char):
    with pytest.raises(URDFError) as info:
        canonicalize(_urdf(**{where: name}))
    message = str(info.value)
    assert "\n" not in message and "\r" not in message and char not in message, message
    assert _code(char) in message, message
    assert (where if where != "robot" else "the robot") in message, message


@pytest.mark.parametrize("name", GOOD)
def test_visible_names_are_kept_as_written(name):
    canonical = canonicalize(_urdf(link=name, joint=name + "_joint"))
    assert [link.name for link in canonical.links] == ["base", name]
    assert [j.name for j in canonical.joints] == [name + "_joint"]
    assert name_problem(name) is None


def test_check_name_names_the_character_and_its_unicode_name():
    with pytest.raises(URDFError) as info:
        check_name("x\u202ey", "the frame", field="frame")
    assert info.value.field == "frame"
    assert unicodedata.name("\u202e") in str(info.value) and "U+202E" in str(info.value)


def test_the_library_and_the_cli_refuse_it_the_same_way(tmp_path, capsys):
    path = tmp_path / "bidi.urdf"
    path.write_text(_urdf(link="tip\u202egpj"), encoding="utf-8")
    with pytest.raises(URDFError, match="U\\+202E"):
        jacserve.load(str(path))
    code, out, err = run_cli(capsys, "info", str(path))
    assert code != 0 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "U+202E" in lines[0] and "\u202e" not in lines[0], err


@pytest.mark.parametrize("name", [*GOOD, "tip\r\nX-Evil: 1", "tip\u202egpj", " edge ", "100%"])
def test_a_header_value_is_visible_ascii_and_decodes_to_the_name(name):
    value = header_value(name)
    assert all(0x20 <= ord(c) < 0x7F for c in value), value
    assert value == value.strip(), value  # no space a parser would drop
    assert unquote(value, errors="strict") == name


def test_a_non_ascii_frame_is_its_utf8_bytes_percent_encoded():
    expected = "gelenk_" + "".join(f"%{b:02X}" for b in "ü".encode())
    headers = label_headers({"frame": "gelenk_ü", "shape": "2,6,1", "expressed_in": "base"})
    assert headers == {
        "X-Jacserve-Frame": expected,
        "X-Jacserve-Shape": "2,6,1",
        "X-Jacserve-Expressed-In": "base",
    }
