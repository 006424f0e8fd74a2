"""What perception calls a low confidence: one threshold for what a photo and a haptic probe say (imports nothing)."""

#: below this confidence an attribute is flagged in the scene (``low_confidence``), whichever sense gave it
LOW_CONFIDENCE = 0.75
