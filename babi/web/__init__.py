"""BaBi in a browser: the face page for the phone's screen, the control page, the event stream.

`WebServer` (server.py) runs inside the daemon; `access` decides who may use it, `messages`
is the wire format of ``/events``, `clients` keeps one slow browser from holding up the
rest, `body_view` supplies the body state the live view draws, `conversation` the last
utterances. The pages are plain files in ``static/``; the face is drawn in the page by
``babi/design/face.js``, the port of `babi.design.face`.
"""
