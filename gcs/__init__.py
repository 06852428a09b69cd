"""gcs: the operator's CLI (Zenoh to the formation manager, MAVLink to the vehicles' GCS links)."""
