"""Every run in the browser: the walker drawn in Drake's Meshcat (the plant's visual geometry,
the stimulated muscles coloured by their stimulation, the reference posture as markers), live
during `hapc simulate --meshcat` and as each results folder's self-contained animation.html;
`hapc replay DIR` serves it again."""

ANIMATION_FILE = "animation.html"  # in every results folder (without --no-animation)
