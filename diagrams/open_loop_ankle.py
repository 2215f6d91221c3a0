"""The open-loop plant under a constant ankle input (CoP offset): slips without any controller.

Writes result.json and replay.html (and, with --svg, the Diagram's picture) into --out.
Run: python diagrams/open_loop_ankle.py [--short] [--out DIR]
"""

import sys

from drake_slip.scripts import diagram_script_main


def main(argv=None) -> int:
    return diagram_script_main("open-loop-ankle", __doc__, argv)


if __name__ == "__main__":
    sys.exit(main())
