"""Topic names, QoS profiles and message helpers shared by the UMIS nodes."""
