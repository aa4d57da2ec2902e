"""Provider-neutral prompts and the client protocol every MLLM backend implements.

A :class:`Prompt` is a system text plus an ordered sequence of blocks, each either text or a PNG
image with a caption. Backends translate it into their own wire format (OpenAI chat messages,
Gemini contents); the cache hashes it (:func:`prompt_digest`) so that an identical prompt always
maps to the same key, whatever the backend.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from typing import Callable, Protocol, Union, runtime_checkable

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class TextBlock:
    text: str


@dataclass(frozen=True)
class ImageBlock:
    """One image for the model: PNG bytes and the caption sent as text right before it."""

    png: bytes
    caption: str
    mime_type: str = "image/png"

    def __post_init__(self) -> None:
        if not isinstance(self.png, (bytes, bytearray)) or not bytes(self.png).startswith(PNG_MAGIC):
            raise ValueError(f"ImageBlock {self.caption!r}: png must be PNG-encoded bytes")

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.png).hexdigest()


Block = Union[TextBlock, ImageBlock]


@dataclass(frozen=True)
class Prompt:
    """System text and ordered user blocks. Immutable; :meth:`extended` returns a new prompt."""

    system: str
    blocks: tuple[Block, ...] = field(default_factory=tuple)
    # A hint to backends that can constrain the output format (Gemini's response_mime_type).
    # It does not change what the model is asked, so it is not part of the cache key.
    expect_json: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "blocks", tuple(self.blocks))
        for b in self.blocks:
            if not isinstance(b, (TextBlock, ImageBlock)):
                raise TypeError(f"prompt blocks must be TextBlock or ImageBlock, got {type(b).__name__}")

    def extended(self, *blocks: Block) -> "Prompt":
        return replace(self, blocks=self.blocks + tuple(blocks))

    @property
    def images(self) -> list[ImageBlock]:
        return [b for b in self.blocks if isinstance(b, ImageBlock)]

    def render_text(self, image_ref: Callable[[ImageBlock], str] | None = None) -> str:
        """The whole prompt as text, images by reference (for transcripts and debugging)."""
        ref = image_ref or (lambda im: f"sha256:{im.sha256[:16]}")
        parts = [f"[system]\n{self.system}"]
        for b in self.blocks:
            if isinstance(b, TextBlock):
                parts.append(b.text)
            else:
                parts.append(f"[image: {b.caption} -> {ref(b)}]")
        return "\n\n".join(parts)

    def to_record(self, image_ref: Callable[[ImageBlock], str] | None = None) -> dict:
        """A JSON-serialisable description (images by reference, never inline)."""
        ref = image_ref or (lambda im: f"sha256:{im.sha256}")
        blocks = []
        for b in self.blocks:
            if isinstance(b, TextBlock):
                blocks.append({"type": "text", "text": b.text})
            else:
                blocks.append({"type": "image", "caption": b.caption, "ref": ref(b), "bytes": len(b.png)})
        return {"system": self.system, "blocks": blocks, "digest": prompt_digest(self)}


def _feed(h: "hashlib._Hash", tag: bytes, payload: bytes) -> None:
    # Length-prefixed fields: no two different prompts can produce the same byte stream.
    h.update(tag)
    h.update(len(payload).to_bytes(8, "big"))
    h.update(payload)


def prompt_digest(prompt: Prompt) -> str:
    """sha256 over the system text and the blocks in order (text, captions and image bytes)."""
    h = hashlib.sha256()
    _feed(h, b"S", prompt.system.encode("utf-8"))
    for b in prompt.blocks:
        if isinstance(b, TextBlock):
            _feed(h, b"T", b.text.encode("utf-8"))
        else:
            _feed(h, b"C", b.caption.encode("utf-8"))
            _feed(h, b"M", b.mime_type.encode("utf-8"))
            _feed(h, b"I", bytes(b.png))
    return h.hexdigest()


@runtime_checkable
class MllmClient(Protocol):
    """One multimodal model behind a single blocking call.

    ``complete`` returns the model's raw text answer or raises (timeouts, HTTP errors, outages);
    validation and re-asking live in :func:`talk2escape.navigation.mllm.ask.ask_validated`.
    Clients may set ``last_latency_s`` after each call: the latency that call stands for (the wall
    time of a real request, the recorded one for a cache hit or a replay). Callers fall back to
    their own wall-clock measurement when it is absent or ``None``.
    """

    name: str  # backend: "openai", "gemini", "offline", "replay", ...
    model: str

    def complete(self, prompt: Prompt) -> str: ...


class MllmError(RuntimeError):
    """A backend could not produce an answer (misconfiguration, missing package or key, bad reply)."""


class MllmConfigError(MllmError):
    """The MLLM configuration or environment is unusable; the message says what to set."""


class RecordedCallError(MllmError):
    """Replay of a call that failed in the recorded run; the message is the recorded description."""


def describe_exception(exc: BaseException, limit: int = 300) -> str:
    """A short, key-free, one-line description of a failed request (as logged and replayed)."""
    from talk2escape.navigation.mllm.keys import redact

    if isinstance(exc, RecordedCallError):
        return str(exc)
    text = " ".join(str(exc).split()) or "(no message)"
    text = f"{type(exc).__name__}: {text}"
    text = redact(text)
    return text if len(text) <= limit else text[: limit - 3] + "..."
