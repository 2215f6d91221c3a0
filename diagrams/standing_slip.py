"""Standing slip without a gait: the recovery controller alone (ankle and one recovery step).

Writes result.json and replay.html (and, with --svg, the Diagram's picture) into --out.
Run: python diagrams/standing_slip.py [--short] [--out DIR]
"""

import sys

from drake_slip.scripts import diagram_script_main


def main(argv=None) -> int:
    return diagram_script_main("standing-slip", __doc__, argv)


if __name__ == "__main__":
    sys.exit(main())
