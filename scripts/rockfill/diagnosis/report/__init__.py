"""The diagnosis report: its files (writer), its figures and its plain-language conclusion."""
