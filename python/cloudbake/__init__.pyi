# Type stub of the cloudbake package (the functions of __init__.py, the Grid of _cloudbake).
import os
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

PathLike = Union[str, bytes, os.PathLike]
Source = Union[PathLike, Dict[str, Any]]
Frames = Union[int, str, Tuple[int, int], range]
IndexBox = Tuple[Sequence[int], Sequence[int]]

class CloudbakeError(Exception):
    exit_code: int
    message: str

class InputError(CloudbakeError, ValueError):
    file: Optional[str]
    line: Optional[int]
    column: Optional[int]
    pointer: Optional[str]
    found: Optional[str]
    expected: Optional[str]
    detail: str

class LimitError(CloudbakeError, MemoryError): ...
class OutputError(CloudbakeError, OSError): ...

class Grid:
    @property
    def voxel_size(self) -> float: ...
    @property
    def transform(self) -> npt.NDArray[np.float64]: ...
    @property
    def active_bbox(self) -> Tuple[List[int], List[int]]: ...
    @property
    def active_voxel_count(self) -> int: ...
    @property
    def leaf_count(self) -> int: ...
    @property
    def metadata(self) -> Dict[str, Union[str, int, float]]: ...
    @property
    def frame(self) -> Optional[int]: ...
    @property
    def has_velocity(self) -> bool: ...
    def to_numpy(self, box: Optional[IndexBox] = None) -> npt.NDArray[np.float32]: ...
    def write(self, path: str, half: bool = False) -> int: ...
    def to_bytes(self, format: str = "vdb", half: bool = False) -> bytes: ...
    def to_pyopenvdb(self) -> Any: ...

def load(path_or_dict: Source) -> Dict[str, Any]: ...
@overload
def bake(input: Source, voxel_size: Optional[float] = None, seed: Optional[int] = None, frames: None = None,
         threads: int = 0, progress: Optional[Callable[[float], object]] = None, velocity: bool = True,
         max_voxels: Optional[int] = None, lod: int = 1) -> Union[Grid, List[Grid]]: ...
@overload
def bake(input: Source, voxel_size: Optional[float] = None, seed: Optional[int] = None, frames: Frames = ...,
         threads: int = 0, progress: Optional[Callable[[float], object]] = None, velocity: bool = True,
         max_voxels: Optional[int] = None, lod: int = 1) -> List[Grid]: ...
@overload
def render(grid_or_path: Union[Grid, PathLike], scene: Optional[PathLike] = None, res: Optional[Tuple[int, int]] = None,
           lighting: Optional[str] = "ontogenetic", samples: Optional[int] = None, threads: int = 0,
           transparent: bool = False, kappa: Optional[float] = None,
           camera: Optional[Sequence[float]] = None, look_at: Optional[Sequence[float]] = None,
           fov: Optional[float] = None, progress: Optional[Callable[[float], object]] = None,
           shutter: Optional[float] = None, fps: Optional[float] = None, lod_bias: float = 0.0,
           no_lod: bool = False, output: None = None) -> npt.NDArray[np.float32]: ...
@overload
def render(grid_or_path: Union[Grid, PathLike], scene: Optional[PathLike] = None, res: Optional[Tuple[int, int]] = None,
           lighting: Optional[str] = "ontogenetic", samples: Optional[int] = None, threads: int = 0,
           transparent: bool = False, kappa: Optional[float] = None,
           camera: Optional[Sequence[float]] = None, look_at: Optional[Sequence[float]] = None,
           fov: Optional[float] = None, progress: Optional[Callable[[float], object]] = None,
           shutter: Optional[float] = None, fps: Optional[float] = None, lod_bias: float = 0.0,
           no_lod: bool = False, *, output: PathLike) -> None: ...
def write_image(array: npt.ArrayLike, path: PathLike, transparent: bool = False) -> None: ...
