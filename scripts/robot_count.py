#!/usr/bin/env python3
"""Prints the robot count of a scenario file: the length of its `robots`
list, 3 (the default team) when it has none. Exit 1 with a message on a file
that is not a YAML mapping or whose `robots` is not a non-empty list.
Used by docker/compose_for.sh and scripts/make_pki.sh, which must agree."""
import sys

import yaml

doc = yaml.safe_load(open(sys.argv[1])) or {}
if not isinstance(doc, dict):
    sys.exit("not a YAML mapping")
r = doc.get("robots", [None] * 3)  # the default team: 3 robots
if not isinstance(r, list) or not r:
    sys.exit("'robots' is not a non-empty list")
print(len(r))
