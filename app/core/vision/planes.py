"""One eye's image as the float32 planes the edge search reads: grey first, then the colour channels."""

from __future__ import annotations

from collections.abc import Sequence
from typing import overload

import cv2
import numpy as np
from numpy.typing import NDArray


def to_gray_float(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    return gray.astype(np.float32)


class Planes(Sequence[NDArray[np.float32]]):
    """Grey first, then the colour planes, as float32, each converted only when first asked for: the
    silhouette search looks at colour only where grey shows no clear step."""

    def __init__(self, image: NDArray[np.uint8]) -> None:
        self._image = image
        self._cache: dict[int, NDArray[np.float32]] = {}

    def __len__(self) -> int:
        return 4 if self._image.ndim == 3 else 1

    @overload
    def __getitem__(self, k: int) -> NDArray[np.float32]: ...
    @overload
    def __getitem__(self, k: slice) -> Sequence[NDArray[np.float32]]: ...

    def __getitem__(self, k: int | slice) -> NDArray[np.float32] | Sequence[NDArray[np.float32]]:
        if isinstance(k, slice):
            return [self[i] for i in range(len(self))[k]]
        if not 0 <= k < len(self):
            raise IndexError(k)
        if k not in self._cache:
            self._cache[k] = to_gray_float(self._image) if k == 0 else self._image[:, :, k - 1].astype(np.float32)
        return self._cache[k]
