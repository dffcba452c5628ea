"""Every run in the browser: each results folder's self-contained animation.html (the walker
side-on on a canvas, the stimulated muscles coloured by their stimulation, the reference point,
with its clock, behaviour, numbers, legend and playback controls), and the run live in Drake's
Meshcat during `hapc simulate --meshcat`; `hapc replay DIR` serves the page again."""

ANIMATION_FILE = "animation.html"  # in every results folder (without --no-animation)
