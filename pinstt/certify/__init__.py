"""The trust boundary: every proof, the certificate, custody, the float32 bound; no training."""
