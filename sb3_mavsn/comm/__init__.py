"""Communication: who receives a message (the communication area) and what it costs."""
