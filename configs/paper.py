"""The original study's set-up as far as the paper states it; meant for a GPU.

The default config already uses the paper's sizes where the paper gives them: 30 reaching
demonstrations, 30 gaze recordings and 50 object placements per intention, and 90
multimodal test episodes (10 per intention). This config adds what the default trades
for CPU time:

* the paper's keyword spotter: Honk's default model ``cnn-trad-pool2`` (the default
  config trains the smaller ``res8-narrow``), with Adam at 1e-3 for 100 epochs, the
  setting recorded on an H100 in ``benchmarks/results/speech-training-*.json``;
* more speakers: the paper's keyword recordings are not public, so this takes more
  speakers than the default's 8 per gender — a choice of ours, not a figure from the
  paper. Every speaker of the world needs an eSpeak voice variant of its own (training,
  calibration and test voices are disjoint), and the variants that sound like women run
  out first: of the 17 (f1-f5, Alicia, Andrea, Annie, anika, aunty, belinda, grandma,
  linda, shelby, steph, steph2, steph3), 4 speak the calibration and test sentences and 4
  talk in the babble noise, leaving 9 for keyword speakers. steph2 and steph3 differ from
  the test voice steph only in formant amplitudes and voicing, so they talk in the babble
  (steph3 in Alicia's place) and Alicia speaks keywords. One count serves both genders
  (``speakers_per_gender``), so this asks for 9 female and 9 male speakers (18 in all; it
  used to ask for 16 per gender with voices shared between speakers, which put the
  spotter's dev/test voices into its training set).

On one H100 that speech training took 16 s with 8 voices per gender; on the 2-core CPU
the run takes far longer than the default's few minutes. Results are whatever comes out:
nothing here is tuned towards the paper's accuracies.
"""

from ml_collections import config_dict

from jaxintent.configs import default


def get_config() -> config_dict.ConfigDict:
    c = default.get_config()
    c.speech.model = "cnn-trad-pool2"
    c.speech.optimizer = "adam"
    c.speech.learning_rate = 1e-3
    c.speech.epochs = 100
    speech = c.world.speech
    speech.female_voices = [*speech.female_voices, "en-gb-x-gbcwmd+Alicia"]
    speech.male_voices = [*speech.male_voices, "en-029+pedro"]
    speech.babble_voices = [v.replace("+Alicia", "+steph3") for v in speech.babble_voices]
    speech.speakers_per_gender = 9  # as many as there are female variants; see above
    return c
