"""The one exception the exporter raises for models it cannot export."""

__all__ = ["ExportError"]


class ExportError(Exception):
    """A model the exporter does not support, or a failed build step.

    Parameters
    ----------
    model_name : str
        Modelica class being exported (e.g. ``"SoftArm.Plant"``).
    reason : str
        What is wrong, in words.
    equation : str, optional
        The offending equation or expression, when there is one.
    """

    def __init__(self, model_name: str, reason: str, equation: str = ""):
        self.model_name = model_name
        self.reason = reason
        self.equation = equation
        text = f"{model_name}: {reason}"
        if equation:
            text += f"\n  in: {equation}"
        super().__init__(text)
