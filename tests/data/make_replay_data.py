"""Write tests/data/replay_eye_in_hand.mcap: 5 frames of a simulated eye-in-hand IBVS run
(diagrams/eye_in_hand_ibvs.yaml, the whole frame rendered, constant depth) recorded with
``drake-vs run --record``, for tests/app/test_replay.py.  Run from the repository:

    python tests/data/make_replay_data.py
"""
import os
import sys

from drake_vs.app import cli

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
#: the overrides the recording was made with (the replay tests use them too)
OVERRIDES = ["stop.max_steps=5", "platform.meshcat=false", "platform.sensor.roi_margin=null",
             "servo.depth=!ConstantDepth {}"]

if __name__ == "__main__":
    args = ["run", os.path.join(ROOT, "diagrams", "eye_in_hand_ibvs.yaml"), "--quiet",
            "--record", os.path.join(HERE, "replay_eye_in_hand.mcap")]
    for o in OVERRIDES:
        args += ["--set", o]
    code = cli.main(args)
    sys.exit(0 if code in (0, 1) else code)
