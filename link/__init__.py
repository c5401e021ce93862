"""The MAVLink side of the vehicle: ``python -m link`` (:mod:`link.adapter`), the ground station (:mod:`link.gcs`)."""
