"""`motionscope export` (placeholder until implemented)."""

from ..errors import MotionscopeError


def register(sub):
    p = sub.add_parser("export", help="(not implemented yet)")
    p.set_defaults(func=run)


def run(args):
    raise MotionscopeError("'export' is not implemented yet")
