"""Limits on a scenario file, so that a hostile one takes at most about a second and bounded memory.

Each is checked before the work it bounds; a file over one fails with a ScenarioError naming it.
"""

#: Bytes per raster cell while :func:`vivae_gym.raster.paint` runs: the float32 raster, and over
#: one layer's window its int32 crossing counts and windings, the even-odd test's int32
#: temporary and the boolean mask.
RASTER_BYTES_PER_CELL = 4 + 4 + 4 + 4 + 1

MAX_FILE_BYTES = 20 * 2**20  # size of the file
MAX_ELEMENTS = 100_000  # XML elements in the file, and element visits once <use> is expanded
MAX_DEPTH = 100  # element nesting, counting <use> references
MAX_COORDINATE = 1e6  # |x|, |y| of any vertex after transforms (px)
MAX_ARENA_SIDE = 16384  # px
MAX_ARENA_CELLS = 2**24  # raster cells: what MAX_RASTER_BYTES allows
MAX_RASTER_BYTES = RASTER_BYTES_PER_CELL * MAX_ARENA_CELLS  # memory to paint the raster (272 MiB)
MAX_PATH_DATA = 500_000  # characters of path data in total (svgelements: ~0.5 MB/s)
MAX_VERTICES = 2_000_000  # after flattening curves
MAX_SHAPES = 10_000  # outlines computed: labelled shapes and the shapes in labelled groups
MAX_RASTER_WORK = 2**28  # cells + crossings the raster fill visits (see insideness.fill_cost)
MAX_CURVE_PIECES = 4096  # line segments per flattened curve segment


def raster_size_error(height: int, width: int) -> str | None:
    """Why a ``height x width`` raster is refused (its memory would exceed
    :data:`MAX_RASTER_BYTES`), or None; checked before anything is allocated."""
    cells = height * width
    need = cells * RASTER_BYTES_PER_CELL
    if need <= MAX_RASTER_BYTES:
        return None
    return (
        f"needs a raster of {cells} cells, {_mib(need)} to paint ({RASTER_BYTES_PER_CELL} bytes "
        f"a cell); at most {MAX_RASTER_BYTES // RASTER_BYTES_PER_CELL} cells, "
        f"{_mib(MAX_RASTER_BYTES)}"
    )


def _mib(size: int) -> str:
    return f"{size / 2**20:.4g} MiB"
