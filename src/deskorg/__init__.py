"""deskorg: learn how a person organises their desk, then organise a new desk for them."""
