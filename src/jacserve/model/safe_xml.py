"""Untrusted model XML (URDF, MJCF) parsed safely, every refusal one line naming the model's kind.

:func:`parse_untrusted` is defusedxml's parse with no DOCTYPE, no entities and no external
references (a billion-laughs or an external-entity upload is refused before any expansion), and
each way a text can fail worded for the user: the DOCTYPE or entities refused, other unsafe XML,
malformed XML (with its line and column, as expat gives them), an ``<?xml encoding="…"?>`` that
Python does not know. Each reader raises its own error class (:class:`~jacserve.core.errors.URDFError`,
:class:`~jacserve.core.errors.MJCFError`), so the caller passes it.
"""

from __future__ import annotations

from collections.abc import Callable
from xml.etree.ElementTree import Element, ParseError

import defusedxml
import defusedxml.ElementTree as SafeET

__all__ = ["parse_untrusted"]


def parse_untrusted(
    data: bytes,
    source: str,
    kind: str,
    error: type[Exception],
    malformed: Callable[[ParseError], str | None] | None = None,
) -> Element:
    """The root element of ``data``, or ``error`` with a one-line message.

    Args:
        data: the XML text.
        source: what to call it in messages (a path, ``"upload"``).
        kind: the model's kind as the messages name it, with its article (``"a URDF"``).
        error: the exception class to raise.
        malformed: optional: a message of the caller's own for a parse error (``None``: the
            plain "malformed XML" line), e.g. to say that the text is xacro.
    """
    try:
        return SafeET.fromstring(data, forbid_dtd=True, forbid_entities=True, forbid_external=True)
    except defusedxml.DTDForbidden:
        raise error(f"{source}: a DOCTYPE is not allowed in {kind}") from None
    except defusedxml.EntitiesForbidden:
        raise error(f"{source}: XML entities are not allowed in {kind}") from None
    except defusedxml.DefusedXmlException as exc:
        raise error(f"{source}: unsafe XML refused ({type(exc).__name__})") from None
    except ParseError as exc:
        message = malformed(exc) if malformed is not None else None
        raise error(message or f"{source}: malformed XML: {exc}") from None
    except LookupError as exc:  # an <?xml encoding="…"?> that Python does not know
        raise error(f"{source}: {str(exc)[:120]}; write the model in UTF-8 (or omit the encoding)") from None
