"""The learned half: the termination classifier (EfficientNet-B1), map rendering and framing, CAMs and saliency areas."""
