"""`motionscope scene` (placeholder until implemented)."""

from ..errors import MotionscopeError


def register(sub):
    p = sub.add_parser("scene", help="(not implemented yet)")
    p.set_defaults(func=run)


def run(args):
    raise MotionscopeError("'scene' is not implemented yet")
