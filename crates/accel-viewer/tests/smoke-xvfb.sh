#!/usr/bin/env bash
# The viewer in a real window, driven like a user: on a virtual X server (Xvfb), the
# test-profile `accel-viewer` opens the bundled demo, and xdotool orbits it (a drag), picks
# (a click), opens a broken file from the file field, takes a screenshot with the panel's
# button, resizes the window, opens the help (F1) and quits (Ctrl+Q). It checks that the
# screen is drawn (not blank), that what should change the picture changes it, that the
# viewer survives each step, and that it exits 0 on its own, in time.
#
# The UI tests (tests/ui.rs) check the same behaviours one by one without a window; this
# checks what they cannot: a real window system, a real swapchain, real input events.
#
# Needs Xvfb, xdotool and ImageMagick (`import`, `compare`, `identify`); without them it
# says so and exits 0. `.ci/run` installs them. ACCEL_VIEWER_BIN names the binary to run
# (default: build the test profile's); ACCEL_SMOKE_SHOTS names a folder to keep the
# screenshots in, to look at what the script saw.
set -euo pipefail
cd "$(dirname "$0")/../../.."

say() { echo "smoke-xvfb: $*"; }
for tool in Xvfb xdotool import compare identify; do
  if ! command -v "$tool" >/dev/null; then
    say "skipped: $tool is not installed (Debian: apt-get install xvfb xdotool imagemagick)"
    exit 0
  fi
done

if [ -z "${ACCEL_VIEWER_BIN:-}" ]; then
  cargo build --profile test --quiet -p accel-viewer --bin accel-viewer
  ACCEL_VIEWER_BIN="${CARGO_TARGET_DIR:-target}/debug/accel-viewer"
fi
[ -x "$ACCEL_VIEWER_BIN" ] || { say "no viewer binary at $ACCEL_VIEWER_BIN"; exit 1; }

work="$(mktemp -d)"
xvfb_pid=""
viewer_pid=""
cleanup() {
  if [ -n "${ACCEL_SMOKE_SHOTS:-}" ]; then
    mkdir -p "$ACCEL_SMOKE_SHOTS" && cp "$work"/*.png "$work"/shots/*.png "$ACCEL_SMOKE_SHOTS"/ 2>/dev/null || true
  fi
  # Only the processes this script started, by their ids.
  [ -n "$viewer_pid" ] && kill "$viewer_pid" 2>/dev/null || true
  [ -n "$xvfb_pid" ] && kill "$xvfb_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
# To stderr: it may be called inside $(...), whose output is a number.
fail() {
  {
    say "FAILED: $*"
    [ -f "$work/viewer.log" ] && sed 's/^/  viewer: /' "$work/viewer.log" | tail -n 20
  } >&2
  exit 1
}
start=$SECONDS

# A display number of its own (Xvfb picks a free one and writes it to fd 3).
Xvfb -displayfd 3 -screen 0 1280x900x24 -nolisten tcp 3>"$work/display" 2>"$work/xvfb.log" &
xvfb_pid=$!
for _ in $(seq 50); do [ -s "$work/display" ] && break; sleep 0.1; done
[ -s "$work/display" ] || fail "Xvfb did not start: $(cat "$work/xvfb.log")"
export DISPLAY=":$(cat "$work/display")"
runtime="$work/runtime"
mkdir -m 700 "$runtime"

# Its own state and screenshot folders: nothing of the user's is read or written.
mkdir "$work/state" "$work/shots"
XDG_RUNTIME_DIR="$runtime" ACCEL_VIEWER_STATE="$work/state" \
  "$ACCEL_VIEWER_BIN" --screenshot-dir "$work/shots" >"$work/viewer.log" 2>&1 &
viewer_pid=$!

alive() { kill -0 "$viewer_pid" 2>/dev/null || fail "the viewer exited $1"; }
shot() { import -window root "$work/$1.png" || fail "import could not read the screen"; }
# Pixels that differ between two screenshots (of the region given as WxH+X+Y, if any).
differ() {
  local a="$work/$1.png" b="$work/$2.png"
  if [ -n "${3:-}" ]; then
    convert "$a" -crop "$3" +repage "$work/crop-a.png"
    convert "$b" -crop "$3" +repage "$work/crop-b.png"
    a="$work/crop-a.png" b="$work/crop-b.png"
  fi
  # AE is a count, printed in %g (1.2e+06 for big ones) and by ImageMagick 7 with a
  # fraction after it, perhaps after a warning line: awk takes the number either way.
  { compare -metric AE "$a" "$b" null: 2>&1 || true; } |
    awk '$1 ~ /^[0-9][0-9.e+]*$/ { n = $1 } END { printf "%d", n }'
}
# Screenshots `name` until it differs from `base` (in REGION, "" for all of it) by more
# than `least` pixels, for up to 15 s (the frames after a click draw the demo's 285 000
# boxes in software, slowly on a busy machine); prints the pixels that differ.
changed() {
  local name=$1 base=$2 region=$3 least=$4 n=0
  for _ in $(seq 30); do
    alive "while waiting for $name"
    shot "$name"
    n="$(differ "$base" "$name" "$region")"
    [ "$n" -gt "$least" ] && break
    sleep 0.5
  done
  echo "$n"
}
# Distinct colours in the view's part of the screen (WxH+X+Y): an empty view, black or
# one colour, has a handful; the demo with its boxes has hundreds.
colours() { convert "$work/$1.png" -crop "$2" +repage -format '%k' info:; }

# The window, then its first frame with the demo drawn (the build takes a few seconds).
window=""
for _ in $(seq 60); do
  alive "before its window appeared"
  window="$(xdotool search --name 'accel viewer' 2>/dev/null | head -n 1 || true)"
  [ -n "$window" ] && break
  sleep 0.5
done
[ -n "$window" ] || fail "no window named 'accel viewer' within 30 s"
for _ in $(seq 60); do
  alive "before it drew the demo"
  shot start
  [ "$(colours start 800x600+400+100)" -gt 50 ] && break
  sleep 0.5
done
view_colours="$(colours start 800x600+400+100)"
[ "$view_colours" -gt 50 ] || fail "the view stayed blank: $view_colours colours"
say "window up after $((SECONDS - start)) s, $view_colours colours in the view"
# Without a window manager nobody gives the window the keyboard: the script does.
xdotool windowfocus "$window" 2>/dev/null || true
sleep 1
shot before

# Orbit: a drag across the view, in steps as a hand would move.
xdotool mousemove 800 400 mousedown 1
for x in 820 850 880 910 940; do xdotool mousemove "$x" 420; sleep 0.1; done
xdotool mouseup 1
moved="$(changed orbited before "" 20000)"
[ "$moved" -gt 20000 ] || fail "the drag did not turn the view: $moved pixels changed"
say "orbit changed $moved pixels"

# Pick: a click in the view dims the tree and draws the ray's boxes.
# Let the view settle first: every box is drawn again once the camera stops.
sleep 1
shot orbited
xdotool mousemove 800 400 click 1
picked="$(changed picked orbited "" 1000)"
[ "$picked" -gt 1000 ] || fail "the click changed nothing: $picked pixels"
say "pick changed $picked pixels"

# A broken file, typed into the file field: an error line, the demo stays, no crash.
printf 'glTF\002\000\000\000garbage' >"$work/broken.glb"
# Where the panel puts things at its default width (the title row, then the tools row,
# then the scene section); a change of the panel's layout moves them.
xdotool mousemove 60 94 click 1
sleep 0.5
xdotool key ctrl+a BackSpace
xdotool type --delay 5 "$work/broken.glb"
xdotool key Return
band="$(changed broken picked 320x60+0+103 200)"
[ "$band" -gt 200 ] || fail "no error line for the broken file: $band pixels changed under the field"
say "broken file: error line shown ($band pixels)"

# The panel's screenshot button writes the window as a new PNG.
xdotool mousemove 141 36 click 1
for _ in $(seq 60); do [ -e "$work/shots/accel-demo-1.png" ] && break; sleep 0.25; done
[ -e "$work/shots/accel-demo-1.png" ] || fail "the Screenshot button wrote nothing: $(ls "$work/shots")"
size="$(identify -format '%wx%h' "$work/shots/accel-demo-1.png")"
[ "$size" = 1280x800 ] || fail "the screenshot is $size, the window 1280x800"
say "screenshot button wrote accel-demo-1.png, $size"

# Resize: the window redraws at its new size.
xdotool windowsize "$window" 900 600
sleep 2
alive "after the resize"
shot resized
geometry="$(xdotool getwindowgeometry "$window" | sed -n 's/.*Geometry: //p')"
[ "$geometry" = 900x600 ] || fail "the window is $geometry after resizing to 900x600"
[ "$(colours resized 500x400+350+100)" -gt 50 ] || fail "the view is blank after the resize"
say "resized to $geometry"

# Help: F1 opens it over the view, Escape closes it.
xdotool windowfocus "$window" 2>/dev/null || true
xdotool mousemove 600 300 key F1
helped="$(changed help resized "" 20000)"
[ "$helped" -gt 20000 ] || fail "F1 showed no help: $helped pixels changed"
xdotool key Escape
closed="$(changed closed help "" 20000)"
[ "$closed" -gt 20000 ] || fail "Escape left the help open: $closed pixels changed"
say "help opened ($helped pixels) and closed"

# Quit: Ctrl+Q closes the window and the viewer exits 0, on its own, in time.
xdotool key ctrl+q
for _ in $(seq 40); do kill -0 "$viewer_pid" 2>/dev/null || break; sleep 0.25; done
if kill -0 "$viewer_pid" 2>/dev/null; then
  fail "still running 10 s after Ctrl+Q"
fi
status=0
wait "$viewer_pid" || status=$?
viewer_pid=""
[ "$status" = 0 ] || fail "the viewer exited $status"
say "passed in $((SECONDS - start)) s"
