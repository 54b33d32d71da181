"""Test FMU: a parameter, an input and two outputs of every FMI 2.0 type.

For every type T of :data:`TYPES` (Real, Integer, Boolean, String, Enumeration):

* ``p_T`` parameter and ``y_T = p_T`` output (no dependencies): a source of type T;
* ``u_T`` input and ``e_T = u_T`` output (direct feedthrough): a probe of type T.

Step counters (no dependencies), after ``n`` steps: ``count = n`` (Integer), ``odd`` =
n is odd (Boolean), ``label = 'step "n", ok'`` (String: a quote and a comma, to test
CSV quoting) and ``phase`` (Enumeration ``Phase``: 1 + n mod 3, i.e. a, b, c, a, ...).
Run-summary values: ``count`` (max, "steps"), ``odd`` (final), ``label`` (final).

Enumeration variables are Integer variables for pythonfmu; :meth:`CoTypes.to_xml`
renames their type element to ``Enumeration`` with the declared type ``Phase``
(items a = 1, b = 2, c = 3) in ``TypeDefinitions``.
"""

from xml.etree.ElementTree import fromstring

from conforming_slave import ConformingSlave

TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
START = {"Real": 0.5, "Integer": 7, "Boolean": True, "String": "start, \"quoted\"",
         "Enumeration": 2}
TYPE_DEFINITIONS = ('<TypeDefinitions><SimpleType name="Phase"><Enumeration>'
                    '<Item name="a" value="1"/><Item name="b" value="2"/>'
                    '<Item name="c" value="3"/></Enumeration></SimpleType></TypeDefinitions>')
ENUMERATIONS = ("p_Enumeration", "u_Enumeration", "y_Enumeration", "e_Enumeration", "phase")


class CoTypes(ConformingSlave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.steps = 0
        for kind in TYPES:
            setattr(self, f"p_{kind}", START[kind])
            setattr(self, f"u_{kind}", START[kind])
            fmi_kind = "Integer" if kind == "Enumeration" else kind
            variability = "discrete" if kind != "Real" else None
            self.declare(f"p_{kind}", "parameter", kind=fmi_kind)
            self.declare(f"u_{kind}", "input", kind=fmi_kind, variability=variability)
            self.declare(f"y_{kind}", "output", kind=fmi_kind, variability=variability,
                         depends_on=(), getter=lambda kind=kind: getattr(self, f"p_{kind}"))
            self.declare(f"e_{kind}", "output", kind=fmi_kind, variability=variability,
                         depends_on=(f"u_{kind}",),
                         getter=lambda kind=kind: getattr(self, f"u_{kind}"))
        self.declare("count", "output", kind="Integer", depends_on=(),
                     getter=lambda: self.steps, summary="max", summary_label="steps")
        self.declare("odd", "output", kind="Boolean", depends_on=(),
                     getter=lambda: self.steps % 2 == 1, summary="final",
                     summary_label="odd")
        self.declare("label", "output", kind="String", depends_on=(),
                     getter=lambda: f'step "{self.steps}", ok', summary="final",
                     summary_label="label")
        self.declare("phase", "output", kind="Integer", depends_on=(),
                     getter=lambda: 1 + self.steps % 3)

    def do_step(self, current_time, step_size):
        self.steps += 1
        return True

    def to_xml(self, model_options=None):
        root = super().to_xml(model_options)
        children = [child.tag for child in root]
        # FMI 2.0 order: ... UnitDefinitions, TypeDefinitions, LogCategories, ...
        after = "UnitDefinitions" if "UnitDefinitions" in children else "CoSimulation"
        root.insert(children.index(after) + 1, fromstring(TYPE_DEFINITIONS))
        for element in root.find("ModelVariables"):
            if element.get("name") in ENUMERATIONS:
                element[0].tag = "Enumeration"
                element[0].set("declaredType", "Phase")
        return root
