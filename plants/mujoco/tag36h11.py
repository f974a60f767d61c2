"""An AprilTag 36h11 tag image, drawn from its code word, for the MuJoCo
plant's textured target board.

The code word and bit layout are those of the AprilTag 3 library's
`tag36h11.c` (BSD-2-Clause, © 2013-2016 The Regents of The University of
Michigan): 36 data bits inside a 1-cell black border (8 × 8 cells, the tag's
"size" as every detector reports it), inside a 1-cell white border (10 × 10).
Bit i, most significant first, is white when set, at cell (BIT_X[i] + 1,
BIT_Y[i] + 1) of the 10 × 10 grid (x right, y down), as the library's
`apriltag_to_image` draws it. tests/tests/mujoco_render.rs checks the drawing
against the library itself: an independent detector decodes it as this id.
"""

import numpy as np

#: The tag the board shows: id 0 of the 587 in the family.
TAG_ID = 0
#: tag36h11 code word of id 0.
CODE = 0x0000000D7E00984B
NBITS = 36
#: Cells from the outer white border's edge to the black border's edge.
WHITE_BORDER_CELLS = 1
#: Cells across the black border (the tag's size).
WIDTH_AT_BORDER = 8
#: Cells across the whole tag, white border included.
TOTAL_WIDTH = 10
BIT_X = (1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4, 3, 2, 5, 4, 3, 4, 1, 1, 1, 1, 1, 2, 2, 2, 3)
BIT_Y = (1, 1, 1, 1, 1, 2, 2, 2, 3, 1, 2, 3, 4, 5, 2, 3, 4, 3, 6, 6, 6, 6, 6, 5, 5, 5, 4, 6, 5, 4, 3, 2, 5, 4, 3, 4)


def cells(code: int = CODE) -> np.ndarray:
    """The 10 × 10 tag as cells, 0 black and 1 white, row 0 at the top."""
    grid = np.zeros((TOTAL_WIDTH, TOTAL_WIDTH), dtype=np.uint8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    start = WHITE_BORDER_CELLS
    for i in range(NBITS):
        if code >> (NBITS - 1 - i) & 1:
            grid[BIT_Y[i] + start, BIT_X[i] + start] = 1
    return grid


def board_image(margin_cells: int, texels_per_cell: int) -> np.ndarray:
    """The tag with `margin_cells` more white cells on every side, each cell
    `texels_per_cell` texels square: an 8-bit grey image, 0 black, 255 white."""
    grid = np.pad(cells(), margin_cells, constant_values=1)
    return np.kron(grid, np.ones((texels_per_cell, texels_per_cell), dtype=np.uint8)) * np.uint8(255)
