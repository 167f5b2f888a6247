"""What the secretary skills (thesis 4.2(2): "scheduling of works, schedule reminders,
sending emails") stand on: the agenda store (`store`) and the time parser (`when`).

The skills themselves are plugins (``plugins/reminders.py``, ``plugins/email.py``), built
on the same plugin API a user's plugin gets; `babi reminders` reads the store directly.
"""
