"""`motionscope batch` (placeholder until implemented)."""

from ..errors import MotionscopeError


def register(sub):
    p = sub.add_parser("batch", help="(not implemented yet)")
    p.set_defaults(func=run)


def run(args):
    raise MotionscopeError("'batch' is not implemented yet")
