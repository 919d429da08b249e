# Fast DDS layer: filled in by the distributed-system work.
