#!/bin/sh
# The man page pdamp(1), made by help2man from pdamp's own help: the top-level help, then each
# command's help (`pdamp help COMMAND`, options and examples) as a section of its own.
#   scripts/man-page.sh PDAMP OUTPUT.1
set -eu
pdamp=$1 out=$2
include=$(mktemp)
trap 'rm -f "$include" "$out.tmp"' EXIT
{
  printf '[DESCRIPTION]\n'
  printf 'pdamp simulates particle dampers (a container of loose balls fixed to a vibrating structure)\n'
  printf 'with the discrete-element method of Lu, Masri and Lu (2009), and searches for the container\n'
  printf 'and particles that minimise the response ratio R. Every quantity is defined in\n'
  printf 'docs/model.md and every design key in docs/design-files.md (installed under the doc folder).\n'
  for cmd in $("$pdamp" --help | sed -n '/^Subcommands:/,$p' | sed -n 's/^  \([a-z]*\) .*/\1/p'); do
    printf '[COMMAND: %s]\n.nf\n' "$cmd"
    # Kept as printed (no fill). Roff: a leading dot or quote would be read as a request, and a
    # backslash as an escape.
    "$pdamp" help "$cmd" | sed -e 's/\\/\\e/g' -e "s/^\([.']\)/\\\\\&\1/"
    printf '.fi\n'
  done
  printf '[EXIT STATUS]\n'
  printf '0 done; 1 no feasible design (optimize, trade) or an unsound case (bench --stress); 2 bad input;\n'
  printf '3 a simulation failed; 124 stopped at --time-limit (simulate, sweep); 130 stopped by a signal.\n'
  printf '[FILES]\n'
  printf 'Shipped designs, studies and bench data under share/pdamp beside the installed binary.\n'
} >"$include"
help2man --no-info --no-discard-stderr --section 1 \
  --name "particle-damper simulation and design optimisation" \
  --include "$include" --output "$out.tmp" "$pdamp"
mv "$out.tmp" "$out"
