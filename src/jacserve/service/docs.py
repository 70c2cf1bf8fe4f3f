"""``GET /docs``: the API reference as one self-contained page (no CDN, works offline).

FastAPI's default ``/docs`` loads Swagger UI's script and styles from a CDN, so on a machine
without internet access (or behind a strict proxy) it is a blank page. This page has its script
and styles inline: it fetches ``/openapi.json`` from this server and lists every endpoint with
its method, summary, description, request body fields and answers. ``/openapi.json`` stays the
machine-readable contract: :func:`install_openapi` serves it, encoded once per schema.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import HTMLResponse, JSONResponse, Response

__all__ = ["DOCS_HTML", "OPENAPI_PATH", "install_docs", "install_openapi"]

#: Where the OpenAPI schema is served.
OPENAPI_PATH = "/openapi.json"

DOCS_HTML = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>jacserve API</title>
<style>
body{font:15px/1.45 system-ui,sans-serif;max-width:60em;margin:2em auto;padding:0 1em;color:#222}
h2{border-bottom:1px solid #ccc;margin-top:2em}
.op{margin:1em 0;padding:.6em .8em;border:1px solid #ddd;border-radius:6px}
.m{display:inline-block;min-width:4.5em;font-weight:bold;font-family:monospace}
.p{font-family:monospace}
table{border-collapse:collapse;margin:.4em 0}
td{padding:.1em .6em;border-top:1px solid #eee;vertical-align:top}
code{background:#f4f4f4;padding:0 .2em}
</style></head><body>
<h1 id="title">jacserve API</h1>
<p id="desc"></p>
<p>Machine-readable: <a href="/openapi.json"><code>/openapi.json</code></a>.
Errors are <code>{"error": {"code", "message"}}</code>.</p>
<div id="ops">Loading /openapi.json …</div>
<script>
const ENT={"&":"&amp;","<":"&lt;",">":"&gt;",'"':"&quot;"};
function esc(s){return String(s==null?"":s).replace(/[&<>"]/g,c=>ENT[c])}
function ref(spec,s){while(s&&s.$ref){s=spec.components.schemas[s.$ref.split("/").pop()]}return s||{}}
function fields(spec,s){s=ref(spec,s);if(!s.properties)return"";let rows="";
 for(const[k,v]of Object.entries(s.properties)){const r=ref(spec,v);
  rows+="<tr><td><code>"+esc(k)+"</code>"+((s.required||[]).includes(k)?" *":"")+"</td><td>"+
  esc(r.description||v.description||"")+"</td></tr>"}
 return"<table>"+rows+"</table>"}
fetch("/openapi.json").then(r=>r.json()).then(spec=>{
 document.getElementById("title").textContent=spec.info.title+" "+spec.info.version;
 document.getElementById("desc").textContent=spec.info.description||"";
 const groups={};
 for(const[path,ops]of Object.entries(spec.paths))for(const[m,op]of Object.entries(ops)){
  const tag=(op.tags||["other"])[0];(groups[tag]=groups[tag]||[]).push([m,path,op])}
 let html="";
 for(const[tag,ops]of Object.entries(groups)){html+="<h2>"+esc(tag)+"</h2>";
  for(const[m,path,op]of ops){
   const body=op.requestBody&&op.requestBody.content;
   const json=body&&body["application/json"];
   html+="<div class='op'><span class='m'>"+esc(m.toUpperCase())+"</span> <span class='p'>"+esc(path)+
    "</span> — "+esc(op.summary||"")+"<div>"+esc(op.description||"")+"</div>"+
    (json?"<div><b>Body</b>"+fields(spec,json.schema)+"</div>":"")+
    (body&&!json?"<div><b>Body</b>: "+esc(Object.keys(body).join(", "))+"</div>":"")+
    "<div><b>Answers</b>: "+esc(Object.keys(op.responses||{}).join(", "))+"</div></div>"}}
 document.getElementById("ops").innerHTML=html;
}).catch(e=>{document.getElementById("ops").textContent="could not load /openapi.json: "+e});
</script></body></html>
"""


def install_docs(app: FastAPI) -> None:
    """Serve :data:`DOCS_HTML` at ``/docs`` (not itself in the schema)."""

    @app.get("/docs", include_in_schema=False)
    def docs() -> HTMLResponse:
        return HTMLResponse(DOCS_HTML)


def install_openapi(app: FastAPI) -> None:
    """Serve ``app.openapi()`` at :data:`OPENAPI_PATH` (not itself in the schema), encoded once.

    FastAPI's own route (``openapi_url``) encodes the 100 KB schema for every request, about 1 ms
    of the event loop each: hundreds of connections pipelining ``GET /openapi.json`` kept the loop
    busy for seconds. Here the bytes are kept until ``app.openapi()`` returns another schema (it
    builds a new one when routes are added, e.g. the debug hooks at start).
    """
    rendered: dict = {}

    async def openapi_json(request: Request) -> Response:
        schema = app.openapi()
        if rendered.get("schema") is not schema:
            rendered["schema"], rendered["body"] = schema, JSONResponse(schema).body
        return Response(rendered["body"], media_type="application/json")

    app.add_route(OPENAPI_PATH, openapi_json, include_in_schema=False)
