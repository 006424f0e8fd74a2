"""The security headers every answer of the study app carries, the server's own refusals included
(no web framework imported: :mod:`.serve` writes some answers before the app sees the request)."""

SECURITY_HEADERS = {
    "X-Content-Type-Options": "nosniff",
    "X-Frame-Options": "DENY",
    # Participant links carry their token in the URL: never leak it in a Referer.
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "default-src 'self'; img-src 'self'; style-src 'self'; script-src 'self'; "
                               "frame-ancestors 'none'; form-action 'self'; base-uri 'none'",
}
