"""Closed-loop walking with slip recovery: the paper's Fig. 6 story (paper-example).

Writes result.json and replay.html (and, with --svg, the Diagram's picture) into --out.
Run: python diagrams/closed_loop_walking.py [--short] [--out DIR]
"""

import sys

from drake_slip.scripts import diagram_script_main


def main(argv=None) -> int:
    return diagram_script_main("closed-loop-walking", __doc__, argv)


if __name__ == "__main__":
    sys.exit(main())
