"""Writing files: result folders and files that appear whole or not at all (staging,
disk faults in one line), locks that no other local user can touch, names that become part
of an output path, and the progress bars of long work.

Knows nothing of control or physics. Imports ``errors`` only (tests/test_layers.py checks
it).
"""
