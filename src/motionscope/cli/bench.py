"""`motionscope bench` (placeholder until implemented)."""

from ..errors import MotionscopeError


def register(sub):
    p = sub.add_parser("bench", help="(not implemented yet)")
    p.set_defaults(func=run)


def run(args):
    raise MotionscopeError("'bench' is not implemented yet")
