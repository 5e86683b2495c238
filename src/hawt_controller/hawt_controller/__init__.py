"""PI pitch controller and gain/delay fault injector nodes."""
