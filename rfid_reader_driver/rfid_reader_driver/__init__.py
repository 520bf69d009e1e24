"""UHF RFID reader driver: scan sequencing and reader backends (simulated and serial)."""
