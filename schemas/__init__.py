"""The tosmnav contract: message types, their codec, key expressions and JSON Schema files."""

from .base import REGISTRY, Message
from .codec import decode, decode_any, encode
from .errors import DecodeError, ErrorCode, TosmError
from .keys import Keys
from .messages import *  # noqa: F401,F403
from .messages import __all__ as _messages_all

__all__ = ["REGISTRY", "Message", "decode", "decode_any", "encode", "DecodeError", "ErrorCode", "TosmError", "Keys",
           *_messages_all]
from . import fleet as _fleet  # noqa: E402,F401  (fleet dispatcher messages and keys)
from . import replica as _replica  # noqa: E402,F401  (knowledge read replicas)
from . import robot as _robot  # noqa: E402,F401  (robot gateway messages and keys)
from . import sensors as _sensors  # noqa: E402,F401  (RGB-D, ultrasonic, perception reports)
