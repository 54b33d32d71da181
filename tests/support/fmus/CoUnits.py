"""Test FMU: values in many units, declared bounds, declared types and an enumeration.

For every unit tag X of :data:`CHANNELS` (``none`` = no unit):

* ``p_X`` parameter and ``y_X = p_X`` output (no dependencies): a source in unit X;
* ``u_X`` input and ``e_X = u_X`` output (direct feedthrough): a probe in unit X.

Bounded parameters: ``T_abs`` [K] in [0, 500], Integer ``n`` in [-3, 3], Enumeration
``level`` (type ``Level``: low = 1, mid = 2, high = 5), ``fraction`` whose bounds [0, 1]
come only from its declared type ``Fraction``, and ``angle`` whose unit (rad) and bounds
[-1, 1] come only from its declared type ``Angle``.

Units the shared base does not define (K, degC, degF, ms) are added to the model
description here, with their factor and offset to SI written as 17-digit decimals.
"""

from xml.etree.ElementTree import SubElement, fromstring

from conforming_slave import ConformingSlave

# unit -> (base-unit exponents, factor, offset) with value_SI = factor * value + offset
EXTRA_UNITS = {
    "K": ({"K": 1}, 1.0, 0.0),
    "degC": ({"K": 1}, 1.0, 273.15),
    "degF": ({"K": 1}, 5.0 / 9.0, 459.67 * 5.0 / 9.0),
    "ms": ({"s": 1}, 1e-3, 0.0),
}
# unit tag of the variable names -> unit (None: no unit)
CHANNELS = {"K": "K", "degC": "degC", "degF": "degF", "ms": "ms", "s": "s", "rad": "rad",
            "deg": "deg", "none": None}
TYPES = """<TypeDefinitions>
  <SimpleType name="Level"><Enumeration>
    <Item name="low" value="1"/><Item name="mid" value="2"/><Item name="high" value="5"/>
  </Enumeration></SimpleType>
  <SimpleType name="Fraction"><Real min="0" max="1"/></SimpleType>
  <SimpleType name="Angle"><Real unit="rad" min="-1" max="1"/></SimpleType>
</TypeDefinitions>"""
DECLARED_TYPES = {"level": "Level", "fraction": "Fraction", "angle": "Angle"}


class CoUnits(ConformingSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._extra_unit = {}
        for tag, unit in CHANNELS.items():
            setattr(self, f"p_{tag}", 0.0)
            setattr(self, f"u_{tag}", 0.0)
            shared = unit if unit not in EXTRA_UNITS else None
            self.declare(f"p_{tag}", "parameter", unit=shared)
            self.declare(f"u_{tag}", "input", unit=shared)
            self.declare(f"y_{tag}", "output", unit=shared, depends_on=(),
                         getter=lambda tag=tag: getattr(self, f"p_{tag}"))
            self.declare(f"e_{tag}", "output", unit=shared, depends_on=(f"u_{tag}",),
                         getter=lambda tag=tag: getattr(self, f"u_{tag}"))
            if unit in EXTRA_UNITS:
                for prefix in "puye":
                    self._extra_unit[f"{prefix}_{tag}"] = unit
        self.T_abs = 300.0
        self.n = 0
        self.level = 1
        self.fraction = 0.5
        self.angle = 0.0
        self.declare("T_abs", "parameter", min=0.0, max=500.0)
        self._extra_unit["T_abs"] = "K"
        self.declare("n", "parameter", kind="Integer", min=-3, max=3)
        self.declare("level", "parameter", kind="Integer")
        self.declare("fraction", "parameter")
        self.declare("angle", "parameter")

    def do_step(self, current_time, step_size):
        return True

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options)
        unit_defs = root.find("UnitDefinitions")
        for name, (exponents, factor, offset) in EXTRA_UNITS.items():
            base = {key: str(value) for key, value in exponents.items()}
            base.update(factor=repr(factor), offset=repr(offset))
            SubElement(SubElement(unit_defs, "Unit", name=name), "BaseUnit", base)
        position = list(root).index(unit_defs)
        root.insert(position + 1, fromstring("".join(line.strip() for line in TYPES.splitlines())))
        for element in root.find("ModelVariables"):
            name = element.get("name")
            type_el = element[0]
            if name in self._extra_unit:
                type_el.set("unit", self._extra_unit[name])
            if name in DECLARED_TYPES:
                type_el.set("declaredType", DECLARED_TYPES[name])
            if name == "level":
                type_el.tag = "Enumeration"
        return root
