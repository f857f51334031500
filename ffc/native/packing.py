"""Pack an FMU: a zip with sorted members, fixed dates and Unix permissions (same inputs, same bytes)."""

from __future__ import annotations

import io
import zipfile

__all__ = ["ZIP_DATE", "deterministic_zip"]

ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def deterministic_zip(members: dict[str, bytes], *, executable: set[str]) -> bytes:
    """The zip of `members` (name -> bytes); names in `executable` get mode 0755, the others 0644."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(members):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name in executable else 0o644) << 16
            info.create_system = 3  # unix, so the permission bits are read
            zf.writestr(info, members[name])
    return buf.getvalue()
