"""Built-in skill: "Tell me a joke" (thesis 6.2), from BaBi's own kid-friendly jokes.

Extra jokes come from config: ``[plugins.jokes] extra = ["...", "..."]``.
"""

from babi.chat.builtin import JOKES, Rule, RuleSkill, joke_rules
from babi.plugins import PluginContext


def setup(ctx: PluginContext) -> None:
    extra = ctx.settings.get("extra", [])
    if not isinstance(extra, list) or not all(isinstance(j, str) and j for j in extra):
        raise TypeError("plugins.jokes.extra must be a list of jokes (strings)")
    rules = joke_rules()
    if extra:
        rules[0] = Rule(rules[0].patterns, [*JOKES, *extra])
    ctx.add_skill(RuleSkill("jokes", rules))
