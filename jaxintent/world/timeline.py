"""When the simulated person looks, speaks and reaches: the timeline of an episode.

Every episode has a clock (:class:`jaxintent.data.Clock`). On the ``"human"`` timeline,
the default, the person's cues come in the order and with the lags people show when they
ask for an object they can see; on the ``"synchronous"`` timeline, kept for an ablation,
every recording ends at the end of the reach (the world of jaxintent 0.1, in which no cue
leads the hand). Times below are relative to the reach's onset (its first wrist sample,
where the gesture recording starts).

The human timeline, each parameter with its source (the means and shares were read in
the sources' abstracts or summaries; where a source gives no spread, the spread is an
assumption and says so):

* **Gaze reaches the target before the hand moves**: the first fixation on the target
  object begins ``target_lead`` before the reach's onset, log-normal with median
  ``target_lead_median`` = 0.56 s: "the first object-related fixation typically led the
  first indication of manipulation by 0.56 s" (Land, Mennie & Rusted 1999, *Perception*
  28:1311). Spread ``target_lead_log_std`` = 0.5 (an assumption: half the median either
  way covers the 0.1-0.15 s saccade lead of a pointing movement to a lit target,
  Prablanc et al. 1979, *Biol Cybern* 35:113, and the up-to-a-second leads of natural
  tasks, Land 2006, *Prog Retin Eye Res* 25:296).
* **Look-ahead fixations**: with probability ``look_ahead_probability`` = 0.2 the person
  glances at the target once well before, ``look_ahead_mean`` = 3 s before the reach's
  onset on average: look-ahead fixations preceded about 20 % of reaches, on average 3 s
  ahead (Mennie, Hayhoe & Sullivan 2007, *Exp Brain Res* 179:427). Spread
  ``look_ahead_std`` = 1 s (an assumption), truncated to lie within the recording and
  before the guiding fixation.
* **Between and around them the target is not simply stared at**: before the guiding
  fixation and after gaze has left the target, fixations land on any location of
  interest alike (the target included, at its base rate); from the guiding fixation until
  gaze leaves, a fixation lands on the target with probability
  ``world.gaze.target_probability`` = 0.6 (people glance elsewhere even while asking for
  an item, Huang et al. 2015, *Front Psychol* 6:1049; see :mod:`jaxintent.world.gaze`),
  the first one on it always.
* **Gaze leaves the target when the hand arrives**: at the end of the reach, with a
  spread of ``gaze_leave_std`` = 0.1 s: the instant gaze exits a landmark coincides with
  the kinematic event there (Johansson et al. 2001, *J Neurosci* 21:6917); the spread is
  an assumption of the order of one fixation's jitter.
* **The keyword follows the eyes by about a second**: the keyword's onset comes
  ``eye_voice`` after the guiding fixation began, log-normal with median
  ``eye_voice_median`` = 0.9 s: "speakers began fixating pictured elements less than a
  second before naming them" (Griffin & Bock 2000, *Psychol Sci* 11:274), "approximately
  one second" (Griffin's summary of the same work). Spread ``eye_voice_log_std`` = 0.3
  (an assumption).
* **The gesture begins before its word, never after**: gestures start before their
  lexical affiliate (ter Bekke, Drijvers & Holler 2024, *Cogn Sci* 48:e13407;
  Morrel-Samuels & Krauss 1992), so the keyword never begins before the reach does: the
  eye-voice lag is drawn from its log-normal truncated below at the target lead.
* **The rest of the sentence follows the template**: the keyword's position within the
  sentence is where eSpeak NG says it (the words before it, the words after it), so
  speech often starts before the reach and may outlast it. A command of 5-8 words lasts
  about 1.5-2.5 s at the world's speaking rates, as short spoken requests do (Levinson &
  Torreira 2015, *Front Psychol* 6:731, also on the 0.6-1.5 s of planning before them).
* **The reach** keeps :mod:`jaxintent.world.reaching`'s minimum-jerk profile and its
  duration (median 1 s; 0.6-1 s for natural reaches, Jeannerod 1984).
* **Recording**: gaze is recorded from ``lead_in`` = 5 s before the reach's onset (long
  enough to hold a look-ahead fixation and the gaze classifier's 3.6 s window before the
  hand moves) to the episode's end, when the reach and the sentence are both over; the
  scene's objects are visible throughout.

These values were fixed from the sources above before any goal was measured on the
world; none is tuned to a classifier's accuracy.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from ml_collections import config_dict
from scipy import special

TIMELINES = ("human", "synchronous")


def default_config() -> config_dict.ConfigDict:
    """The human timeline's parameters; each one's source is in the module docstring."""
    c = config_dict.ConfigDict()
    c.lead_in = 5.0                  # s of gaze recorded before the reach's onset
    c.target_lead_median = 0.56      # s, first target fixation before the reach (Land 1999)
    c.target_lead_log_std = 0.5      # log-normal spread (assumption)
    c.look_ahead_probability = 0.2   # share of reaches with a look-ahead (Mennie 2007)
    c.look_ahead_mean = 3.0          # s before the reach's onset (Mennie 2007)
    c.look_ahead_std = 1.0           # s (assumption)
    c.gaze_leave_std = 0.1           # s around the reach's end (assumption; Johansson 2001)
    c.eye_voice_median = 0.9         # s, target fixation to keyword onset (Griffin & Bock 2000)
    c.eye_voice_log_std = 0.3        # log-normal spread (assumption)
    return c


class Events(NamedTuple):
    """The cue times of E episodes, in seconds from each reach's onset."""

    target: np.ndarray      # [E] ≤ 0: the guiding fixation on the target begins
    look_ahead: np.ndarray  # [E] < target: a look-ahead fixation begins (NaN: none)
    leave: np.ndarray       # [E] gaze leaves the target (about the reach's end)
    keyword: np.ndarray     # [E] ≥ 0: the spoken keyword begins
    reach_end: np.ndarray   # [E] > 0: the reach's last wrist sample


def timeline_of(world: config_dict.ConfigDict, timeline: str | None = None) -> str:
    """The timeline to generate: ``timeline`` if given, else ``world.timeline`` (a world
    section without one, from before timelines existed, is ``"synchronous"``)."""
    if timeline is not None:
        return check_timeline(timeline, "timeline")
    return check_timeline(world.get("timeline", "synchronous"))


def check_timeline(name: str, field: str = "world.timeline") -> str:
    """``name`` if it is a timeline; ``ValueError`` naming ``field`` otherwise."""
    if name not in TIMELINES:
        raise ValueError(f"{field} must be one of {list(TIMELINES)}, got {name!r}")
    return name


def check_config(config: config_dict.ConfigDict) -> None:
    """Raises ``ValueError`` naming the ``world.timing`` field that is out of range."""
    for field in ("lead_in", "target_lead_median", "look_ahead_mean", "eye_voice_median"):
        if not config[field] > 0:
            raise ValueError(f"world.timing.{field} must be positive, got {config[field]}")
    for field in ("target_lead_log_std", "look_ahead_std", "gaze_leave_std",
                  "eye_voice_log_std"):
        if not config[field] >= 0:
            raise ValueError(f"world.timing.{field} must be ≥ 0, got {config[field]}")
    if not 0 <= config.look_ahead_probability <= 1:
        raise ValueError(f"world.timing.look_ahead_probability must lie in [0, 1], got "
                         f"{config.look_ahead_probability}")


def draw_events(config: config_dict.ConfigDict, reach_durations: np.ndarray,
                rng: np.random.Generator) -> Events:
    """The cue times of one episode per reach duration, drawn as the module docstring says.

    Args:
      config: the ``world.timing`` section (:func:`default_config`).
      reach_durations: [E] s from each reach's first to its last sample.
      rng: the only source of randomness.
    """
    check_config(config)
    d = np.asarray(reach_durations, np.float64)
    e = d.size
    lead = config.target_lead_median * np.exp(config.target_lead_log_std
                                              * rng.standard_normal(e))
    # A look-ahead long enough before the guiding fixation to be a fixation of its own,
    # within the recording: a normal truncated to that range (by resampling).
    earliest, latest = config.lead_in - 0.1, lead + 0.3
    look = rng.uniform(size=e) < config.look_ahead_probability
    ahead = np.full(e, np.nan)
    todo = look & (latest < earliest)
    while todo.any():
        draw = config.look_ahead_mean + config.look_ahead_std * rng.standard_normal(e)
        fits = todo & (draw >= latest) & (draw <= earliest)
        ahead[fits] = draw[fits]
        todo &= ~fits
    # The eye-voice lag from its log-normal truncated below at the lead (the keyword never
    # begins before the reach), by the inverse of its distribution function.
    sigma = max(float(config.eye_voice_log_std), 1e-9)
    floor = special.ndtr(np.log(lead / config.eye_voice_median) / sigma)
    u = floor + (1.0 - floor) * rng.uniform(size=e)
    lag = config.eye_voice_median * np.exp(sigma * special.ndtri(np.clip(u, 1e-12, 1 - 1e-12)))
    lag = np.maximum(lag, lead)
    leave = d + config.gaze_leave_std * rng.standard_normal(e)
    return Events(target=-lead, look_ahead=-ahead, leave=np.maximum(leave, 0.0),
                  keyword=lag - lead, reach_end=d)
