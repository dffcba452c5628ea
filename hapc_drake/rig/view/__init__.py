"""The live view's parts (hapc_drake.rig.live_view assembles them):

snapshot.py  what one update shows, filled alike from a live tick and a ticks.csv row
readout.py   the numbers as one HTML block (one message per update for all of them)
page.py      the Bokeh document of one browser page, redrawn from the latest snapshot
server.py    the Bokeh server in a thread of its own, behind the token and Host gate
replay.py    a finished session's ticks.csv played through the same page
"""
