"""Gait libraries: many gaits in one SQLite file.

- :mod:`~gaitopt.library.store` — :class:`Library`: add, query, export; safe under crashes and
  parallel writers; knows no solver or style (derived values come from the writer);
- :mod:`~gaitopt.library.reading` — files that may be damaged or read-only: opening, row
  decoding, listing ids with bounded work (shared by the store and the health check);
- :mod:`~gaitopt.library.health` — damaged files: ``check`` and ``repair``.
"""

from gaitopt._compat import lazy_exports

__getattr__, __dir__ = lazy_exports(
    __name__,
    {
        "Library": "store",
        "LibraryEntry": "store",
        "LibraryError": "store",
        "DamagedGaitWarning": "store",
        "point_key": "store",
        "point_flag": "store",
        "check_file": "health",
        "repair": "health",
        "salvage": "health",
    },
    fallback=("store", "health"),  # gaitopt.library was the module store is now
)
