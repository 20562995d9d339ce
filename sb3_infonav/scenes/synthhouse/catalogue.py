"""The SynthHouse object catalogue: what each object class looks like and where it stands.

An object class is a stack of axis-aligned boxes ("parts") in the object's own frame: lateral
position across its front, depth from its back (the side that faces a wall) to its front, and
height. Every part has a material: two colours mixed by a procedural texture. Classes differ in
silhouette (the part stack), size, colour and texture, so a target image identifies its class;
instances of a class vary a little in colour and height, so recognising a class is not matching
one exact picture.

Novel goal classes (``envs/synthhouse.json``) are built from the same vocabulary of parts,
colours and textures as the known ones, in combinations no known class has (a panelled wooden
body like ``SideTable`` but waist-high and wide as ``Dresser``; a pedestal with a figure like
``FloorLamp``'s pole and shade as ``Statue``), so recognising them needs the image, not a
memorised class.

Placement follows AI2-THOR's rooms: appliances stand on kitchen counters (``on="Cabinet"``),
furniture against walls, small items in corners, tables in the middle with chairs around them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Texture kinds of :class:`Material` (see :func:`sb3_infonav.scenes.synthhouse.renderer.texture_mix`).
TEXTURES = ("solid", "stripes_u", "stripes_v", "checker", "dots", "grid", "grain", "noise", "books", "gradient")


@dataclass(frozen=True)
class Material:
    """Two colours mixed by a texture.

    :param colour: base RGB colour
    :param colour2: second RGB colour, shown where the texture is 1
    :param texture: one of :data:`TEXTURES`
    :param scale: texture period in metres along the face (u) and up the face (v)
    """

    colour: tuple[int, int, int]
    colour2: tuple[int, int, int] = (0, 0, 0)
    texture: str = "solid"
    scale: tuple[float, float] = (0.1, 0.1)

    def __post_init__(self) -> None:
        if self.texture not in TEXTURES:
            raise ValueError(f"unknown texture {self.texture!r}, expected one of {TEXTURES}")


@dataclass(frozen=True)
class Part:
    """One box of an object, in metres in the object's frame.

    :param z: (bottom, top) height
    :param material: the box's material
    :param lateral: (left, right) across the object's front, from its left side
    :param depth: (back, front) from the object's back
    A start below zero, or an end at or below zero, counts from the far side: ``(0.02, -0.02)`` is the
    full extent less 2 cm at each end, ``(0.0, 0.0)`` the full extent.
    """

    z: tuple[float, float]
    material: Material
    lateral: tuple[float, float] = (0.0, 0.0)
    depth: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class ObjectClass:
    """An object class of the catalogue.

    :param name: class name, AI2-THOR's where it has one
    :param footprint: (lateral, depth) in grid cells of 0.25 m
    :param parts: the boxes that draw it
    :param place: ``"wall"`` (back to a wall), ``"corner"``, ``"center"`` (free all round),
        ``"table"`` (beside a ``DiningTable`` or ``Desk``, facing it) or ``"on"`` (on top of :attr:`on`)
    :param on: the supporting class when ``place == "on"``
    :param variants: room category -> parts that replace :attr:`parts` there (a kitchen sink is not a bathroom sink)
    """

    name: str
    footprint: tuple[int, int]
    parts: tuple[Part, ...]
    place: str = "wall"
    on: str | None = None
    variants: dict[str, tuple[Part, ...]] = field(default_factory=dict)

    def parts_for(self, category: str) -> tuple[Part, ...]:
        return self.variants.get(category, self.parts)


def _m(colour, colour2=(0, 0, 0), texture="solid", scale=(0.1, 0.1)) -> Material:
    return Material(tuple(colour), tuple(colour2), texture, tuple(scale))


WOOD = _m((150, 100, 60), (120, 78, 45), "grain", (0.06, 0.5))
DARK_WOOD = _m((90, 58, 35), (70, 44, 26), "grain", (0.05, 0.5))
LIGHT_WOOD = _m((205, 165, 115), (180, 140, 95), "grain", (0.07, 0.5))
COUNTERTOP = _m((215, 215, 205), (170, 170, 165), "noise", (0.03, 0.03))
CHROME = _m((195, 200, 210), (150, 155, 165), "gradient", (0.3, 0.3))
WHITE_CERAMIC = _m((242, 242, 240), (225, 228, 232), "gradient", (0.5, 0.5))
BLACK = _m((35, 35, 38), (55, 55, 60), "solid")

_WALL_UNIT = Part((0.0, 0.86), _m((150, 100, 60), (95, 62, 38), "grid", (0.25, 0.43)), depth=(0.0, -0.02))
_TOP = Part((0.86, 0.92), COUNTERTOP)

CATALOGUE: tuple[ObjectClass, ...] = (
    # ---------------------------------------------------------------- kitchen
    ObjectClass(
        "Fridge",
        (3, 3),
        (
            Part((0.0, 1.1), _m((236, 236, 240), (200, 200, 208), "stripes_v", (1.0, 1.05)), (0.02, -0.02), (0.0, -0.03)),
            Part((1.1, 1.85), _m((236, 236, 240), (190, 192, 200), "stripes_u", (0.65, 0.1)), (0.02, -0.02), (0.0, -0.03)),
        ),
    ),
    ObjectClass("Cabinet", (2, 2), (_WALL_UNIT, _TOP)),
    ObjectClass(
        "StoveBurner",
        (2, 2),
        (
            Part((0.0, 0.9), _m((60, 60, 66), (25, 25, 28), "grid", (0.5, 0.3))),
            Part((0.9, 0.94), _m((30, 30, 30), (210, 50, 20), "dots", (0.25, 0.25)), (0.02, -0.02), (0.02, -0.02)),
        ),
    ),
    ObjectClass(
        "Sink",
        (2, 2),
        (
            Part((0.0, 0.86), _m((225, 225, 215), (185, 185, 175), "grid", (0.25, 0.43)), depth=(0.0, -0.02)),
            Part((0.86, 0.9), _m((160, 168, 178), (120, 128, 140), "gradient", (0.5, 0.5))),
            Part((0.9, 1.18), CHROME, (0.22, -0.22), (0.0, 0.08)),
        ),
        variants={
            "bathroom": (
                Part((0.0, 0.78), WHITE_CERAMIC, (0.16, -0.16), (0.08, -0.2)),
                Part((0.78, 0.92), WHITE_CERAMIC, (0.02, -0.02), (0.0, -0.02)),
                Part((0.92, 1.15), CHROME, (0.22, -0.22), (0.0, 0.07)),
            )
        },
    ),
    ObjectClass(
        "Microwave",
        (2, 2),
        (Part((0.92, 1.22), _m((40, 40, 44), (110, 140, 150), "stripes_u", (0.5, 0.3)), (0.02, -0.02), (0.06, -0.08)),),
        place="on",
        on="Cabinet",
    ),
    ObjectClass(
        "Toaster",
        (2, 2),
        (Part((0.92, 1.1), _m((205, 35, 35), (240, 120, 120), "stripes_v", (0.1, 0.05)), (0.14, -0.14), (0.14, -0.14)),),
        place="on",
        on="Cabinet",
    ),
    ObjectClass(
        "CoffeeMaker",
        (2, 2),
        (Part((0.92, 1.3), _m((30, 30, 30), (235, 125, 20), "stripes_v", (0.1, 0.19)), (0.13, -0.13), (0.06, -0.18)),),
        place="on",
        on="Cabinet",
    ),
    ObjectClass(
        "DiningTable",
        (4, 3),
        (
            Part((0.0, 0.72), DARK_WOOD, (0.35, -0.35), (0.3, -0.3)),
            Part((0.72, 0.78), LIGHT_WOOD),
        ),
        place="center",
    ),
    ObjectClass(
        "Chair",
        (2, 2),
        (
            Part((0.0, 0.45), CHROME, (0.18, -0.18), (0.18, -0.18)),
            Part((0.45, 0.52), _m((190, 40, 60), (150, 25, 45), "checker", (0.05, 0.05)), (0.04, -0.04), (0.04, -0.04)),
            Part((0.52, 0.98), _m((190, 40, 60), (150, 25, 45), "checker", (0.05, 0.05)), (0.04, -0.04), (0.04, 0.1)),
        ),
        place="table",
    ),
    ObjectClass(
        "GarbageCan",
        (2, 2),
        (
            Part((0.0, 0.6), _m((40, 140, 60), (25, 100, 40), "stripes_u", (0.04, 0.1)), (0.1, -0.1), (0.1, -0.1)),
            Part((0.6, 0.66), _m((25, 90, 35)), (0.08, -0.08), (0.08, -0.08)),
        ),
        place="corner",
    ),
    ObjectClass(
        "HousePlant",
        (2, 2),
        (
            Part((0.0, 0.32), _m((185, 90, 50), (150, 70, 40), "stripes_v", (0.1, 0.08)), (0.13, -0.13), (0.13, -0.13)),
            Part((0.32, 1.05), _m((45, 150, 45), (20, 90, 25), "dots", (0.08, 0.08)), (0.03, -0.03), (0.03, -0.03)),
        ),
        place="corner",
    ),
    # ---------------------------------------------------------------- living room
    ObjectClass(
        "Sofa",
        (6, 3),
        (
            Part((0.0, 0.44), _m((55, 85, 175), (40, 65, 140), "checker", (0.08, 0.08))),
            Part((0.44, 0.88), _m((55, 85, 175), (40, 65, 140), "checker", (0.08, 0.08)), depth=(0.0, 0.22)),
            Part((0.44, 0.62), _m((45, 70, 150)), (0.0, 0.15), (0.0, 0.0)),
            Part((0.44, 0.62), _m((45, 70, 150)), (-0.15, 0.0), (0.0, 0.0)),
        ),
    ),
    ObjectClass(
        "Television",
        (4, 2),
        (
            Part((0.0, 0.45), DARK_WOOD),
            Part((0.45, 0.55), BLACK, (0.4, -0.4), (0.15, 0.3)),
            Part((0.55, 1.2), _m((25, 45, 120), (70, 150, 230), "gradient", (0.5, 0.65)), (0.02, -0.02), (0.12, 0.24)),
        ),
    ),
    ObjectClass(
        "FloorLamp",
        (2, 2),
        (
            Part((0.0, 0.05), BLACK, (0.08, -0.08), (0.08, -0.08)),
            Part((0.05, 1.3), _m((185, 150, 60)), (0.22, -0.22), (0.22, -0.22)),
            Part((1.3, 1.7), _m((248, 232, 170), (230, 205, 130), "stripes_u", (0.05, 0.1)), (0.04, -0.04), (0.04, -0.04)),
        ),
        place="corner",
    ),
    ObjectClass(
        "Box",
        (2, 2),
        (Part((0.0, 0.45), _m((195, 152, 92), (150, 108, 58), "stripes_u", (0.22, 0.1)), (0.03, -0.03), (0.03, -0.03)),),
        place="center",
    ),
    ObjectClass(
        "Statue",
        (2, 2),
        (
            Part((0.0, 0.7), _m((232, 232, 226), (200, 200, 195), "noise", (0.04, 0.04)), (0.06, -0.06), (0.06, -0.06)),
            Part((0.7, 1.45), _m((150, 105, 45), (110, 75, 30), "gradient", (0.3, 0.75)), (0.17, -0.17), (0.17, -0.17)),
        ),
        place="corner",
    ),
    ObjectClass(
        "CoffeeTable",
        (4, 2),
        (
            Part((0.0, 0.36), BLACK, (0.05, -0.05), (0.05, -0.05)),
            Part((0.36, 0.44), _m((120, 200, 205), (90, 170, 180), "gradient", (0.5, 0.5))),
        ),
        place="center",
    ),
    ObjectClass(
        "Bookshelf", (4, 2), (Part((0.0, 1.8), _m((110, 70, 40), (0, 0, 0), "books", (0.05, 0.36)), depth=(0.0, -0.02)),)
    ),
    ObjectClass(
        "ArmChair",
        (3, 3),
        (
            Part((0.0, 0.42), _m((205, 160, 40), (175, 130, 25), "grid", (0.12, 0.12))),
            Part((0.42, 0.95), _m((205, 160, 40), (175, 130, 25), "grid", (0.12, 0.12)), depth=(0.0, 0.2)),
        ),
        place="corner",
    ),
    # ---------------------------------------------------------------- bedroom
    ObjectClass(
        "Bed",
        (5, 7),
        (
            Part((0.0, 0.3), WOOD),
            Part((0.3, 0.56), _m((130, 60, 140), (185, 120, 195), "stripes_v", (0.2, 0.1)), (0.03, -0.03), (0.03, -0.03)),
            Part((0.56, 0.68), _m((248, 248, 248)), (0.12, -0.12), (0.1, 0.4)),
            Part((0.3, 1.15), WOOD, depth=(0.0, 0.07)),
        ),
    ),
    ObjectClass(
        "Dresser",
        (4, 2),
        (Part((0.0, 1.0), _m((205, 165, 115), (120, 85, 50), "stripes_v", (0.2, 0.25)), depth=(0.0, -0.02)),),
    ),
    ObjectClass(
        "SideTable",
        (2, 2),
        (Part((0.0, 0.55), _m((95, 60, 38), (60, 38, 22), "grid", (0.25, 0.28)), (0.02, -0.02), (0.0, -0.04)),),
    ),
    ObjectClass(
        "Lamp",
        (2, 2),
        (
            Part((0.55, 0.74), WHITE_CERAMIC, (0.2, -0.2), (0.2, -0.2)),
            Part((0.74, 1.02), _m((215, 60, 60), (240, 140, 100), "gradient", (0.3, 0.3)), (0.08, -0.08), (0.08, -0.08)),
        ),
        place="on",
        on="SideTable",
    ),
    ObjectClass(
        "Mirror",
        (2, 1),
        (
            Part((0.0, 1.85), _m((205, 172, 60), (170, 140, 40), "grain", (0.03, 0.3)), depth=(0.0, 0.06)),
            Part((0.12, 1.72), _m((190, 215, 230), (120, 150, 175), "gradient", (1.6, 1.6)), (0.05, -0.05), (0.0, 0.08)),
        ),
    ),
    ObjectClass(
        "Desk",
        (4, 2),
        (
            Part((0.0, 0.72), _m((240, 240, 238)), (0.0, 0.06), (0.0, -0.04)),
            Part((0.0, 0.72), _m((240, 240, 238)), (-0.06, 0.0), (0.0, -0.04)),
            Part((0.25, 0.72), _m((70, 70, 75)), (0.06, -0.06), (0.0, 0.05)),
            Part((0.72, 0.77), _m((240, 240, 238), (210, 210, 205), "stripes_u", (0.25, 0.1))),
        ),
    ),
    # ---------------------------------------------------------------- bathroom
    ObjectClass(
        "Toilet",
        (2, 3),
        (
            Part((0.0, 0.42), WHITE_CERAMIC, (0.1, -0.1), (0.15, -0.05)),
            Part((0.42, 0.46), _m((150, 200, 230)), (0.08, -0.08), (0.2, -0.04)),
            Part((0.3, 0.82), WHITE_CERAMIC, (0.03, -0.03), (0.0, 0.2)),
        ),
    ),
    ObjectClass(
        "Bathtub",
        (6, 3),
        (
            Part((0.0, 0.55), _m((222, 236, 246), (180, 200, 215), "grid", (0.15, 0.15))),
            Part((0.55, 0.58), _m((90, 155, 220), (150, 200, 240), "stripes_u", (0.1, 0.1)), (0.08, -0.08), (0.08, -0.08)),
        ),
        place="corner",
    ),
    ObjectClass(
        "Towel",
        (2, 1),
        (
            Part((0.5, 1.3), _m((40, 170, 170), (240, 240, 240), "stripes_v", (0.15, 0.2)), (0.04, -0.04), (0.0, 0.1)),
            Part((1.3, 1.35), CHROME, depth=(0.0, 0.12)),
        ),
    ),
    ObjectClass(
        "ToiletPaper",
        (1, 1),
        (
            Part((0.0, 0.55), CHROME, (0.1, -0.1), (0.1, -0.1)),
            Part((0.45, 0.8), _m((250, 250, 250), (205, 205, 205), "stripes_v", (0.1, 0.12)), (0.03, -0.03), (0.03, -0.03)),
        ),
        place="corner",
    ),
)

CLASSES: dict[str, ObjectClass] = {c.name: c for c in CATALOGUE}

#: What a room of each category holds, in placement order: (class, how many) drawn per room, most
#: important first so that a small room keeps its goal objects. Optional items end the list.
ROOM_PLANS: dict[str, tuple[tuple[str, int], ...]] = {
    "kitchen": (
        ("Fridge", 1),
        ("Sink", 1),
        ("StoveBurner", 1),
        ("Cabinet", 3),
        ("Microwave", 1),
        ("Toaster", 1),
        ("CoffeeMaker", 1),
        ("DiningTable", 1),
        ("Chair", 2),
        ("GarbageCan", 1),
        ("HousePlant", 1),
    ),
    "living_room": (
        ("Sofa", 1),
        ("Television", 1),
        ("CoffeeTable", 1),
        ("Bookshelf", 1),
        ("FloorLamp", 1),
        ("ArmChair", 1),
        ("Statue", 1),
        ("HousePlant", 1),
        ("Box", 1),
        ("GarbageCan", 1),
    ),
    "bedroom": (
        ("Bed", 1),
        ("SideTable", 1),
        ("Lamp", 1),
        ("Dresser", 1),
        ("Mirror", 1),
        ("Desk", 1),
        ("Chair", 1),
        ("Cabinet", 1),
        ("Statue", 1),
        ("GarbageCan", 1),
        ("Box", 1),
    ),
    "bathroom": (
        ("Toilet", 1),
        ("Sink", 1),
        ("Bathtub", 1),
        ("Cabinet", 1),
        ("Towel", 1),
        ("ToiletPaper", 1),
        ("GarbageCan", 1),
    ),
}

#: Structure materials per room category: floors and walls are drawn from these per house.
FLOORS: dict[str, tuple[Material, ...]] = {
    "kitchen": (
        _m((200, 200, 190), (150, 150, 145), "checker", (0.3, 0.3)),
        _m((180, 160, 130), (120, 110, 95), "grid", (0.4, 0.4)),
    ),
    "living_room": (
        _m((160, 110, 70), (130, 85, 50), "grain", (0.15, 1.2)),
        _m((120, 80, 55), (95, 60, 40), "grain", (0.12, 1.0)),
    ),
    "bedroom": (
        _m((150, 140, 170), (130, 120, 150), "noise", (0.05, 0.05)),
        _m((170, 150, 120), (145, 125, 100), "noise", (0.05, 0.05)),
    ),
    "bathroom": (
        _m((230, 235, 240), (160, 170, 180), "grid", (0.15, 0.15)),
        _m((190, 215, 225), (140, 165, 180), "grid", (0.2, 0.2)),
    ),
}
WALLS: dict[str, tuple[Material, ...]] = {
    "kitchen": (_m((235, 225, 190), (215, 205, 170), "grid", (0.3, 0.15)), _m((215, 230, 215), (195, 210, 195), "solid")),
    "living_room": (
        _m((225, 205, 175), (205, 185, 155), "stripes_u", (0.2, 0.2)),
        _m((200, 185, 205), (180, 165, 185), "solid"),
    ),
    "bedroom": (
        _m((190, 210, 230), (170, 190, 215), "dots", (0.25, 0.25)),
        _m((230, 215, 200), (210, 190, 175), "stripes_u", (0.3, 0.3)),
    ),
    "bathroom": (
        _m((225, 240, 245), (180, 200, 210), "grid", (0.2, 0.2)),
        _m((240, 230, 225), (200, 190, 185), "grid", (0.15, 0.15)),
    ),
}
CEILING = _m((245, 245, 242))
DOOR_FRAME = _m((240, 240, 235), (200, 200, 195), "solid")


def semantic_ids() -> dict[str, int]:
    """Class name -> value in the ``semantic`` modality (0 unused, 1 ceiling, 2 floor, 3 wall, then the catalogue)."""
    ids = {"ceiling": 1, "floor": 2, "wall": 3}
    ids.update({c.name: 4 + i for i, c in enumerate(CATALOGUE)})
    return ids
