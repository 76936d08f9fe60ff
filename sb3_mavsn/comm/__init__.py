"""Communication: who receives a message (the communication area), the map autoencoder that codes
it, what it costs (the bandwidth meter) and the protocol of one episode that ties them together."""
