"""The security headers every answer of the study app carries, the server's own refusals included
(no web framework imported: :mod:`.serve` writes some answers before the app sees the request), and the
wait both ask of a client they turn away for now."""

#: seconds a refused client (too many connections or requests, a locked database) is asked to wait
#: (``Retry-After``)
RETRY_AFTER = 5

SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    # Participant links carry their token in the URL: never leak it in a Referer.
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; img-src 'self'; style-src 'self'; script-src 'self'; "
                               "frame-ancestors 'none'; form-action 'self'; base-uri 'none'",
}
