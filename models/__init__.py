"""Model data shipped with ffcore (installed as the package ``ffcore.models``)."""
