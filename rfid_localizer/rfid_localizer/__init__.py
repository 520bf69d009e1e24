"""RFID localizer node: read sequences in, polar-grid / likelihood / fused target estimates out."""
