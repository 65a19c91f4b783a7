"""File helpers shared by every writer: atomic writes, content hashes."""

from grav_design.io.atomic import atomic_path, atomic_write_bytes, atomic_write_text, content_hash

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "content_hash"]
