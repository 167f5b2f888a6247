"""Built-in skill: BaBi's small talk (thesis 6.2), answered before any chat backend."""

from babi.chat.builtin import RuleSkill, smalltalk_rules
from babi.plugins import PluginContext


def setup(ctx: PluginContext) -> None:
    ctx.add_skill(RuleSkill("smalltalk", smalltalk_rules()))
