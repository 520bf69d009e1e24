"""Simulated UHF readers, ROS-free: what the simulation answers with, never what a robot runs.

:mod:`rfid_sim.physical_reader` writes readers from the link budget (patch antenna, power
law, fading, reverse link), apart from the localizer's models; :mod:`rfid_sim.truth_readers`
makes readers that differ from a belief as real ones do (scaled, faded, per tag).
"""
