"""What each command does, beyond parsing its arguments: glue over the packages below (a run's
folder with the paper's outputs, the small commands' text)."""
