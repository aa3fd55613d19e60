"""``pacing serve``: the web page (needs the web extra)."""
from __future__ import annotations

from ..errors import InputError


def register(sub) -> None:
    p = sub.add_parser("serve", help="the web page: upload a course, set the rider, get the plan (needs pacing[web])")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=8000, help="port (default 8000; 0 picks a free one)")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_serve)


def cmd_serve(args) -> int:
    try:
        from ..web.app import serve
    except ImportError as exc:
        raise InputError(f"pacing serve needs the web extra ({exc.name} is missing): pip install 'pacing[web]'") from None
    return serve(host=args.host, port=args.port)
