"""`motionscope eval` (placeholder until implemented)."""

from ..errors import MotionscopeError


def register(sub):
    p = sub.add_parser("eval", help="(not implemented yet)")
    p.set_defaults(func=run)


def run(args):
    raise MotionscopeError("'eval' is not implemented yet")
