"""Reader for the subset of Stage worldfiles that describes a FlyKites world.

Understood::

    include "robots.inc"                      # relative to the including file
    define NAME PARENT ( property value ... child ( ... ) )
    floorplan ( bitmap "map.png" size [x y z] pose [x y z a] boundary 1 )
    position ( name "robot_1" pose [x y z a] ranger ( sensor ( range [0 10] ) ) )

The first model whose type derives from ``floorplan`` (or any model with a
``bitmap``) is the map: the bitmap is stretched over ``size`` metres and
centred on ``pose`` (Stage semantics), so the grid origin is
``(pose.x - size.x/2, pose.y - size.y/2)``.  A bitmap pixel is free iff its
grey value is >= 250.  Later models with a bitmap add their dark pixels as
obstacles.  Every top-level model deriving from ``position`` is a robot start
(one named ``operator`` is the operator's start instead); the first
``range [min max]`` (or ``range_max``) of a ranger, sensor or laser gives the
world's sensor range (reported by ``world info``; a mission senses the config's
``sensor_range_m``, and ``flykites run`` warns when the two differ).  All other properties and models of Stage's own types are
accepted and ignored.
"""

import math
import os
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ..errors import InputError
from ..grid import Grid
from . import raster
from .image import read_grey
from .model import MAX_AREA_M2, World

# Model types Stage (3 and 4) knows without a define, plus the conventional
# map.inc/pioneer.inc names that worldfiles use as if they were built in.
BUILTIN_TYPES = frozenset({
    "model", "position", "ranger", "sensor", "laser", "sonar", "camera", "blobfinder",
    "fiducial", "fiducialfinder", "actuator", "gripper", "blinkenlight", "lightindicator",
    "bumper", "ptz", "wifi", "power", "speech", "audio", "block", "floorplan", "window",
    "zone", "load", "charger", "gui", "logging", "simulation", "lasers", "sonars", "ranger_sensor",
})
RANGE_TYPES = frozenset({"ranger", "sensor", "laser", "sonar"})
_SPECIAL = '()[]"#'
MAX_DEPTH = 64      # nesting of models; deeper input is rejected rather than recursed into
MAX_INCLUDES = 32   # include depth


@dataclass
class Token:
    kind: str      # "word", "string", "(", ")", "[", "]"
    value: str
    path: str
    line: int


@dataclass
class Property:
    name: str
    values: List[Token]
    path: str
    line: int

    def numbers(self, count_min: int, count_max: int) -> List[float]:
        """The values as finite numbers; InputError unless count_min..count_max of them."""
        if not count_min <= len(self.values) <= count_max:
            want = str(count_min) if count_min == count_max else f"{count_min} to {count_max}"
            raise InputError(self.path, f"expected {want} numbers, got {len(self.values)}",
                             line=self.line, field=self.name)
        out = []
        for tok in self.values:
            try:
                value = float(tok.value) if tok.kind == "word" else float("nan")
            except ValueError:
                value = float("nan")
            if not math.isfinite(value):
                raise InputError(self.path, f"expected a number, got {tok.value!r}",
                                 line=tok.line, field=self.name)
            out.append(value)
        return out

    def text(self) -> str:
        if len(self.values) != 1:
            raise InputError(self.path, "expected a single value", line=self.line, field=self.name)
        return self.values[0].value


@dataclass
class Entity:
    type: str
    path: str
    line: int
    props: Dict[str, Property] = field(default_factory=dict)
    children: List["Entity"] = field(default_factory=list)


@dataclass
class Define:
    name: str
    parent: str
    body: Entity


@dataclass
class WorldFile:
    """A parsed worldfile (with its includes): top-level models and the defines."""

    entities: List[Entity]
    defines: Dict[str, Define]
    properties: Dict[str, Property]


# ----------------------------------------------------------------------------- tokens

def tokenize(text: str, path: str) -> List[Token]:
    """Split worldfile text into tokens with 1-based line numbers.

    Raises:
        InputError: an unterminated string.
    """
    tokens: List[Token] = []
    i, n, line = 0, len(text), 1
    while i < n:
        ch = text[i]
        if ch == "\n":
            line += 1
            i += 1
        elif ch.isspace():
            i += 1
        elif ch == "#":
            while i < n and text[i] != "\n":
                i += 1
        elif ch in "()[]":
            tokens.append(Token(ch, ch, path, line))
            i += 1
        elif ch == '"':
            j = i + 1
            while j < n and text[j] not in '"\n':
                j += 1
            if j >= n or text[j] != '"':
                raise InputError(path, "unterminated string", line=line)
            tokens.append(Token("string", text[i + 1:j], path, line))
            i = j + 1
        else:
            j = i
            while j < n and not text[j].isspace() and text[j] not in _SPECIAL:
                j += 1
            # An index glued to a name (Stage's point[0]) is part of the word.
            if j < n and text[j] == "[":
                k = j + 1
                while k < n and text[k].isdigit():
                    k += 1
                if k > j + 1 and k < n and text[k] == "]":
                    j = k + 1
            tokens.append(Token("word", text[i:j], path, line))
            i = j
    return tokens


# ----------------------------------------------------------------------------- parser

class _Parser:
    def __init__(self) -> None:
        self.defines: Dict[str, Define] = {}
        self.entities: List[Entity] = []
        self.properties: Dict[str, Property] = {}
        self.stack: List[str] = []
        self.depth = 0

    def parse_file(self, path: str, line: Optional[int] = None,
                   parent: Optional[str] = None) -> None:
        real = os.path.realpath(path)
        if real in self.stack:
            raise InputError(parent or path, f"include cycle: {path} includes itself", line=line,
                             field="include")
        if len(self.stack) >= MAX_INCLUDES:
            raise InputError(parent or path, f"includes nested more than {MAX_INCLUDES} deep",
                             line=line, field="include")
        text = _read_text(path, parent, line)
        self.stack.append(real)
        self.parse_top(tokenize(text, path), path)
        self.stack.pop()

    def parse_top(self, toks: List[Token], path: str) -> None:
        i = 0
        while i < len(toks):
            tok = toks[i]
            if tok.kind == "word" and tok.value == "include":
                if i + 1 >= len(toks) or toks[i + 1].kind != "string":
                    raise InputError(path, "expected a quoted file name after include",
                                     line=tok.line, field="include")
                name = toks[i + 1].value
                target = name if os.path.isabs(name) else os.path.join(os.path.dirname(path), name)
                if not os.path.isfile(target):
                    raise InputError(path, f"included file not found: {name}", line=tok.line,
                                     field="include")
                self.parse_file(target, tok.line, path)
                i += 2
            elif tok.kind == "word" and tok.value == "define":
                i = self.parse_define(toks, i)
            else:
                i, item = self.parse_statement(toks, i)
                if isinstance(item, Entity):
                    self.entities.append(item)
                else:
                    self.properties[item.name] = item

    def parse_define(self, toks: List[Token], i: int) -> int:
        tok = toks[i]
        if (i + 3 >= len(toks) or toks[i + 1].kind != "word" or toks[i + 2].kind != "word"
                or toks[i + 3].kind != "("):
            raise InputError(tok.path, "expected: define NAME PARENT ( ... )", line=tok.line,
                             field="define")
        name, parent = toks[i + 1].value, toks[i + 2].value
        self.check_type(parent, toks[i + 2])
        body = Entity(parent, tok.path, tok.line)
        i = self.parse_body(toks, i + 3, body)
        self.defines[name] = Define(name, parent, body)
        return i

    def parse_statement(self, toks: List[Token], i: int):
        tok = toks[i]
        if tok.kind != "word":
            what = "string" if tok.kind == "string" else f"'{tok.value}'"
            hint = " (unbalanced parentheses or brackets)" if tok.kind in ")]" else ""
            raise InputError(tok.path, f"unexpected {what}{hint}", line=tok.line)
        if tok.value in ("include", "define"):
            raise InputError(tok.path, f"'{tok.value}' is only allowed at the top level",
                             line=tok.line, field=tok.value)
        if i + 1 >= len(toks):
            raise InputError(tok.path, "property has no value", line=tok.line, field=tok.value)
        nxt = toks[i + 1]
        if nxt.kind == "(":
            self.check_type(tok.value, tok)
            entity = Entity(tok.value, tok.path, tok.line)
            return self.parse_body(toks, i + 1, entity), entity
        if nxt.kind == "[":
            values: List[Token] = []
            j = i + 2
            while True:
                if j >= len(toks):
                    raise InputError(tok.path, "'[' is never closed", line=nxt.line, field=tok.value)
                if toks[j].kind == "]":
                    break
                if toks[j].kind not in ("word", "string"):
                    raise InputError(tok.path, f"'[' is never closed (found '{toks[j].value}')",
                                     line=nxt.line, field=tok.value)
                values.append(toks[j])
                j += 1
            return j + 1, Property(tok.value, values, tok.path, tok.line)
        if nxt.kind in ("word", "string"):
            return i + 2, Property(tok.value, [nxt], tok.path, tok.line)
        raise InputError(tok.path, f"property has no value (found '{nxt.value}')", line=tok.line,
                         field=tok.value)

    def parse_body(self, toks: List[Token], i: int, entity: Entity) -> int:
        """Parse from the '(' at ``i`` to its ')'; returns the index after it."""
        opening = toks[i]
        if self.depth >= MAX_DEPTH:
            raise InputError(opening.path, f"models nested more than {MAX_DEPTH} deep",
                             line=opening.line, field=entity.type)
        self.depth += 1
        i += 1
        while True:
            if i >= len(toks):
                raise InputError(opening.path, f"'(' of {entity.type} is never closed",
                                 line=opening.line, field=entity.type)
            if toks[i].kind == ")":
                self.depth -= 1
                return i + 1
            i, item = self.parse_statement(toks, i)
            if isinstance(item, Entity):
                entity.children.append(item)
            else:
                entity.props[item.name] = item

    def check_type(self, name: str, tok: Token) -> None:
        if name not in self.defines and name not in BUILTIN_TYPES:
            raise InputError(tok.path, f"unknown model type '{name}' (not a Stage type and "
                             "not defined before use)", line=tok.line, field=name)


def _read_text(path: str, parent: Optional[str], line: Optional[int]) -> str:
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except OSError as exc:
        raise InputError(parent or path, f"cannot read {path} ({exc.strerror})", line=line) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(path, "not a text file (expected a Stage worldfile)") from None
    if "\x00" in text:
        raise InputError(path, "not a text file (expected a Stage worldfile)")
    return text


def parse_worldfile(path: str) -> WorldFile:
    """Parse a worldfile and its includes (syntax and model types only)."""
    parser = _Parser()
    parser.parse_file(path)
    return WorldFile(parser.entities, parser.defines, parser.properties)


def parse_worldfile_text(text: str, path: str = "<text>") -> WorldFile:
    """Parse worldfile text; includes are resolved relative to ``path``."""
    parser = _Parser()
    parser.stack.append(os.path.realpath(path))
    parser.parse_top(tokenize(text, path), path)
    return WorldFile(parser.entities, parser.defines, parser.properties)


# ----------------------------------------------------------------------------- semantics

def type_chain(wf: WorldFile, type_name: str) -> List[str]:
    """``type_name`` and its define ancestors down to a built-in type."""
    chain = [type_name]
    seen = {type_name}
    while chain[-1] in wf.defines:
        parent = wf.defines[chain[-1]].parent
        if parent in seen:  # `define model model (...)` style redefinition of a built-in
            break
        chain.append(parent)
        seen.add(parent)
    return chain


def effective_props(wf: WorldFile, entity: Entity) -> Dict[str, Property]:
    """Properties of ``entity`` with defaults inherited from its defines."""
    props: Dict[str, Property] = {}
    for name in reversed(type_chain(wf, entity.type)):
        if name in wf.defines:
            props.update(wf.defines[name].body.props)
    props.update(entity.props)
    return props


def effective_children(wf: WorldFile, entity: Entity) -> List[Entity]:
    children: List[Entity] = []
    for name in reversed(type_chain(wf, entity.type)):
        if name in wf.defines:
            children.extend(wf.defines[name].body.children)
    return children + entity.children


def _is_map(wf: WorldFile, entity: Entity) -> bool:
    chain = type_chain(wf, entity.type)
    return "floorplan" in chain or (chain[-1] == "model" and "bitmap" in effective_props(wf, entity))


def _sensor_range(wf: WorldFile, entities: Sequence[Entity], depth: int = 0) -> Optional[float]:
    for entity in entities:
        chain = type_chain(wf, entity.type)
        props = effective_props(wf, entity)
        if RANGE_TYPES.intersection(chain):
            for key, count in (("range", 2), ("range_max", 1)):
                if key in props:
                    value = props[key].numbers(count, count)[-1]
                    if not value > 0:
                        raise InputError(props[key].path, f"the largest range must be > 0 m, got {value:g}",
                                         line=props[key].line, field=key)
                    return value
        if depth < 8:
            found = _sensor_range(wf, effective_children(wf, entity), depth + 1)
            if found is not None:
                return found
    return None


def _pose(prop: Optional[Property]) -> Tuple[float, float, float]:
    """(x, y, yaw) of a Stage 4 ``[x y z a]`` or Stage 3 ``[x y a]`` pose."""
    if prop is None:
        return 0.0, 0.0, 0.0
    v = prop.numbers(3, 4)
    return v[0], v[1], (v[3] if len(v) == 4 else v[2])


def _bitmap_occupied(props: Dict[str, Property], entity: Entity) -> Tuple[np.ndarray, Property]:
    bitmap = props["bitmap"]
    name = bitmap.text()
    target = name if os.path.isabs(name) else os.path.join(os.path.dirname(bitmap.path), name)
    grey = read_grey(target, line=bitmap.line, field="bitmap", source=bitmap.path)
    return raster.image_to_world_rows(raster.occupied_from_grey(grey)), bitmap


def _extent(props: Dict[str, Property], entity: Entity) -> Tuple[float, float, float, float]:
    """(size_x, size_y, pose_x, pose_y) of a bitmap model; InputError on bad values."""
    if "size" not in props:
        raise InputError(entity.path, f"{entity.type} has no size [x y z]", line=entity.line,
                         field="size")
    size = props["size"].numbers(2, 3)
    if not (size[0] > 0 and size[1] > 0):
        raise InputError(props["size"].path, "size must be positive", line=props["size"].line,
                         field="size")
    if size[0] * size[1] > MAX_AREA_M2:
        raise InputError(props["size"].path, f"map of {size[0]:g} x {size[1]:g} m is larger than "
                         f"{MAX_AREA_M2:g} m^2 (expected a size in metres)", line=props["size"].line,
                         field="size")
    px, py, yaw = _pose(props.get("pose"))
    if abs(yaw) > 1e-9:
        pose = props["pose"]
        raise InputError(pose.path, "rotated bitmap models are not supported (use a = 0)",
                         line=pose.line, field="pose")
    return size[0], size[1], px, py


def load_stage_world(path: str, resolution: float = 0.1) -> World:
    """Load a Stage worldfile as a :class:`World` with ``resolution`` m/cell.

    Raises:
        InputError: syntax errors, unknown model types, a missing bitmap or size,
        no floorplan, or a robot pose outside the map or inside an obstacle; the
        error names the file, line and field.
    """
    wf = parse_worldfile(path)
    maps = [e for e in wf.entities if _is_map(wf, e)]
    if not maps:
        raise InputError(path, "no floorplan (a model with a bitmap) in the world")
    floor = maps[0]
    props = effective_props(wf, floor)
    if "bitmap" not in props:
        raise InputError(floor.path, f"{floor.type} has no bitmap", line=floor.line, field="bitmap")
    sx, sy, px, py = _extent(props, floor)
    occ_img, _ = _bitmap_occupied(props, floor)
    h, w = occ_img.shape
    shape = (max(1, int(round(sy / resolution))), max(1, int(round(sx / resolution))))
    occ = raster.resample_occupied(occ_img, sx / w, sy / h, resolution, shape)
    if "boundary" in props and props["boundary"].text() not in ("0", "0.0"):
        occ[0, :] = occ[-1, :] = True
        occ[:, 0] = occ[:, -1] = True
    grid = raster.grid_from_occupied(occ, resolution, (px - sx / 2.0, py - sy / 2.0))
    for extra in maps[1:]:
        _add_obstacle_bitmap(wf, extra, grid)

    starts: List[Tuple[float, float]] = []
    names: List[str] = []
    operator: Optional[Tuple[float, float]] = None
    robots = [e for e in wf.entities if type_chain(wf, e.type)[-1] == "position"]
    for robot in robots:
        rprops = effective_props(wf, robot)
        x, y, _ = _pose(rprops.get("pose"))
        pose_prop = rprops.get("pose")
        where = (pose_prop.path, pose_prop.line) if pose_prop else (robot.path, robot.line)
        cell = grid.cell_of((x, y))
        if not grid.inside(cell):
            raise InputError(where[0], f"start pose ({x:g}, {y:g}) is outside the map",
                             line=where[1], field="pose")
        if grid.data[cell] != 0:
            raise InputError(where[0], f"start pose ({x:g}, {y:g}) is inside an obstacle",
                             line=where[1], field="pose")
        name = rprops["name"].text() if "name" in rprops else f"{robot.type}_{len(names) + 1}"
        if name == "operator":
            operator = (x, y)
        else:
            starts.append((x, y))
            names.append(name)
    if operator is None:
        if starts:
            operator = starts[0]
        else:
            from .model import bottom_left_start
            try:
                operator = bottom_left_start(grid)
            except InputError as exc:
                raise InputError(path, exc.message) from None
    sensor = _sensor_range(wf, robots) if robots else None
    if sensor is None:
        sensor = _sensor_range(wf, wf.entities)
    name = os.path.splitext(os.path.basename(path))[0]
    return World(name=name, truth=grid, starts=starts, operator_start=operator, source=path,
                 sensor_range_m=sensor, start_names=names)


def _add_obstacle_bitmap(wf: WorldFile, entity: Entity, grid: Grid) -> None:
    """Mark the dark pixels of another bitmap model as obstacles (nearest pixel per cell)."""
    props = effective_props(wf, entity)
    sx, sy, px, py = _extent(props, entity)
    occ_img, _ = _bitmap_occupied(props, entity)
    h, w = occ_img.shape
    rows, cols = np.indices(grid.shape)
    centres = grid.centers_of(np.stack([rows.ravel(), cols.ravel()], axis=1))
    u = (centres[:, 0] - (px - sx / 2.0)) / sx * w
    v = (centres[:, 1] - (py - sy / 2.0)) / sy * h
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    hit = np.zeros(u.shape, dtype=bool)
    hit[inside] = occ_img[v[inside].astype(int), u[inside].astype(int)]
    grid.data[hit.reshape(grid.shape)] = 100
