"""The kitchen scenario of the original study, as far as the paper describes it.

Scene frame (metres): x from the seated person across the table, y to the person's left,
z up, floor at z = 0. The table top is at 0.75 m; the person sits at its near edge
(x ≈ -0.55); the robot stands on the far side, facing the person.

Locations are deliberately ambiguous, as in the original set-up: tomato, potato and roll
lie within 8 cm of each other, so gaze and reaching alone confuse them; keywords that
sound alike (tomato/potato, roll/bowl, coke/… ) make speech confuse other pairs. All
locations lie within reach of both the person's right arm (≤ 0.75 m from the shoulder)
and the robot (≤ 0.8 m from its shoulder).
"""

from collections.abc import Sequence

from ml_collections import config_dict

# Probability that each scene object stands in the working area, per intention.
# Columns follow OBJECTS. The habits overlap on purpose (board and knife go with roll,
# tomato and potato alike), so objects alone cannot separate every intention.
OBJECTS = ("cutting_board", "tomato", "bowl", "coke", "water", "sponge", "glass", "knife")
HABITS = {
    #            board tomato bowl coke water sponge glass knife
    "board":    (0.05, 0.60, 0.30, 0.10, 0.15, 0.10, 0.15, 0.80),  # has knife + food, no board
    "tomato":   (0.85, 0.05, 0.40, 0.10, 0.15, 0.10, 0.15, 0.80),  # board + knife ready
    "potato":   (0.80, 0.30, 0.50, 0.10, 0.15, 0.20, 0.15, 0.60),  # like tomato, more bowl
    "roll":     (0.80, 0.30, 0.20, 0.15, 0.15, 0.10, 0.20, 0.85),  # board and knife with roll
    "bowl":     (0.50, 0.60, 0.05, 0.10, 0.15, 0.10, 0.15, 0.50),  # cut food, nothing to put it in
    "dressing": (0.30, 0.50, 0.85, 0.10, 0.15, 0.10, 0.15, 0.30),  # a salad bowl waits
    "coke":     (0.15, 0.10, 0.15, 0.05, 0.10, 0.10, 0.90, 0.10),  # an empty glass
    "towel":    (0.30, 0.10, 0.20, 0.20, 0.50, 0.80, 0.40, 0.20),  # cleaning up
    "stand_up": (0.10, 0.05, 0.10, 0.30, 0.30, 0.20, 0.30, 0.05),  # done; little left out
}

# (name, keyword, location of interest [x, y, z]).
INTENTIONS = (
    ("board", "board", (-0.05, -0.40, 0.76)),
    ("tomato", "tomato", (0.00, 0.00, 0.79)),
    ("potato", "potato", (0.03, 0.07, 0.79)),
    ("roll", "roll", (-0.05, 0.06, 0.79)),
    ("bowl", "bowl", (-0.15, 0.25, 0.78)),
    ("dressing", "dressing", (-0.20, 0.38, 0.86)),
    ("coke", "coke", (-0.10, -0.25, 0.86)),
    ("towel", "towel", (-0.35, -0.45, 0.80)),
    ("stand_up", "stand", (-0.40, 0.30, 0.95)),  # the robot offers its arm at the left side
)

# Intentions whose commands do not fit "... the {keyword}".
TEMPLATES = {
    "stand_up": (
        "could you help me {keyword} up",
        "help me {keyword} up please",
        "i want to {keyword} up",
    ),
}


def get_scenario(intentions: Sequence[str] | None = None) -> config_dict.ConfigDict:
    """The kitchen scenario, or the part of it that holds only some intentions.

    Args:
      intentions: the names of the intentions to keep, in the order of every probability
        vector (``["tomato", "bowl", "coke", "towel"]``: recordings of four intentions);
        ``None`` keeps all nine. Objects, habits and the scene stay the kitchen's.

    Returns:
      The ``scenario`` section of a config (``jaxintent.scenario.Scenario.from_dict``).
    """
    known = [n for n, _, _ in INTENTIONS]
    kept = known if intentions is None else list(intentions)
    unknown = [n for n in kept if n not in known]
    if unknown:
        raise ValueError(f"kitchen.get_scenario: unknown intentions {unknown}; the kitchen "
                         f"has {known}")
    chosen = [next(i for i in INTENTIONS if i[0] == name) for name in kept]
    s = config_dict.ConfigDict()
    s.intentions = [
        {"name": n, "keyword": k, "location": list(loc), "templates": list(TEMPLATES.get(n, ()))}
        for n, k, loc in chosen
    ]
    s.objects = list(OBJECTS)
    s.habits = [list(HABITS[n]) for n, _, _ in chosen]
    s.working_area_center = [-0.28, 0.0]
    s.working_area_radius = 0.17
    s.table_height = 0.75
    s.eye_position = [-0.58, 0.0, 1.20]
    s.shoulder_position = [-0.55, -0.18, 1.05]
    s.wrist_rest = [-0.42, -0.15, 0.80]
    s.robot_base = [0.25, -0.05, 0.75]
    s.robot_yaw = 3.141592653589793  # faces the person (-x)
    s.unknown_words = [
        "please", "give", "me", "the", "could", "you", "hand", "pass", "want", "get", "help",
    ]
    s.sentence_templates = [
        "could you pass me the {keyword} please",
        "give me the {keyword}",
        "please hand me the {keyword}",
        "i want the {keyword}",
        "could you get me the {keyword}",
        "pass the {keyword} please",
    ]
    return s
