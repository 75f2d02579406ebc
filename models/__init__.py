"""The joint and marginal forecasters (torch), their training, inference and forecast metrics."""
