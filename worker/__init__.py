"""The capture worker (issue 4): capture, patrol stations, and the durable hand-off to the API.

So far: the durable outbound queue (``queue``) and the pure watchdog and reporting rules (``watchdog``).
"""
