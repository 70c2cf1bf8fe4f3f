"""The verification layer: jacserve against Pinocchio, native code and finite differences; the benchmark."""
