#!/usr/bin/env bash
# Screenshot a run's HTML report in headless Chromium (no display needed).
#
#   scripts/screenshot_report.sh RUN [OUT.png] [HEIGHT]
#
# Builds the report first if RUN/report/index.html is missing (`poem report RUN --quiet`),
# then renders the page 1280 px wide and HEIGHT px tall (default 6000: most of a report) to
# OUT.png (default RUN/report/screenshot.png). Needs Chromium: on Debian/Ubuntu
# `apt-get install chromium` (or the smaller `chromium-headless-shell`). The command it runs:
#
#   chromium --headless --no-sandbox --disable-gpu --hide-scrollbars \
#            --window-size=1280,6000 --screenshot=OUT.png file:///abs/path/RUN/report/index.html
set -euo pipefail
run=${1:?usage: scripts/screenshot_report.sh RUN [OUT.png] [HEIGHT]}
index="$run/report/index.html"
out=${2:-$run/report/screenshot.png}
height=${3:-6000}
if [[ ! -f $index ]]; then
  poem report "$run" --quiet >/dev/null
fi
browser=""
for c in chromium chromium-headless-shell chromium-browser google-chrome; do
  if command -v "$c" >/dev/null 2>&1; then browser=$c; break; fi
done
if [[ -z $browser ]]; then
  echo "screenshot_report.sh: no Chromium found; install it with: apt-get install chromium" >&2
  exit 2
fi
url="file://$(cd "$(dirname "$index")" && pwd)/index.html"
out_abs="$(cd "$(dirname "$out")" && pwd)/$(basename "$out")"
"$browser" --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --window-size="1280,$height" --screenshot="$out_abs" "$url" 2>/dev/null
echo "$out_abs"
